"""Collapsed Gibbs samplers of the spatiotemporal topic model (numba), one kernel per schedule.

:func:`refine_sweeps` (systematic sweeps) and :func:`refine_realtime` (ROST's realtime
schedule) choose cells; both refine a cell with :func:`_resample_cell` (inlined), or with
:func:`_resample_cell32` where the model's topic columns are exactly 32 (K from 25 to 32, the
default K = 32), over one state record, :class:`GibbsState`. The conditional (DESIGN.md) for word w in cell c,
the word removed, is

    p(k) ∝ (n_kw + β) / (n_k + βV) · (m_ck + α),   m_c = own counts + g_sigma · neighbours',

computed densely in float32 over the live topics (vectorised, topics padded to blocks of
``BLOCK``). The pool m is gathered once per visit: while a cell is refined only its own counts
change and the pool follows them, so nothing is stale (exact sequential Gibbs).

Where the time goes (profiled with ``perf`` and by variants on the bench's corpora, K = 32 and
100): mostly not in the arithmetic -- running the pool gather, the dense conditional or the
draw's search twice added 0-12%, 3-20% and 7-30% -- but in latency: chains of dependent cache misses for each
randomly picked cell (its word range, then its words, then their topic-word rows), the serial
float adds of the draw's running sums, and mispredicted keep/move branches (on corpora where most
words change topic) discarding the next word's work. Hence: cells are picked a batch ahead and
each cell's data is fetched in stages (:func:`_refine_picks`); the next word's conditional is
computed before this word's draw and patched at the two topics a move changes; running sums
are add trees (:func:`_block_prefix`). Spelling out the state record in inlined helpers costs
nothing only because the kernels are compiled without reference counting (``_nrt=False``;
with it, every array of the record was counted at each inlined call, a third of the time).

Measured since (issue 17: A/B against this code in one process, runs interleaved, ns per
resample): at K = 32 a resample costs about 27 ns plus 38 ns when the word moves (moves per
resample over the bench's 20 sweeps: planted 0.25, planted50 0.52, planted20x400 0.70, uniform
0.91; the realtime schedule moves more, its old frames staying less refined). Dropping the
draw's search (an ablation, not a sampler) saves 35-40% where most words move, yet computing it
and ignoring its result costs as much as using it; caches matter little (a 500-word, 4-frame
corpus is 6% faster at K = 32). None of these paid, all reverted: a branch-free block search
(+0-5% at K = 32, -2-6% at K = 100 where it sums every block; float selects become branches on
x86, so the sum below the block must be looked up; kept for up to 32 live topics only: +2-5% on
uniform, -8% to +4% on the others, within the noise of a loaded machine), starting the search at the block of most
pool mass or of the last move (-5-10%), real add trees in :func:`_block_prefix` (fast-math lets
LLVM turn the tree back into a chain of 8 adds; compiled without reassociation: +-1%), keeping
1/(n_k + 1 + beta V) so a move's division is off the path to the next draw (+-1%), keeping the
pool times 1/(n_k + beta V) as one array (-1-10%), recomputing p[z] and the patched old values
instead of loading them, the conditional two words ahead (-5-10%), block-wide vector reads and
writes of p, ma and idf against failed store-to-load forwarding (-5-15%), preparing the next
cell's pool and first conditional during a cell's last word (-7-10%), a float32 uniform (+-2%),
prefetching 6 words ahead (-3%), row views to cut live registers (-3%).

The 32-lane kernel (issue 17, second pass): ablations of the previous kernel at K = 32 on
uniform words (converged state, ns per resample; the machine shared with another job, load
about 2 on 2 cores) put 60 ns at 20 ns when every word keeps its topic, of which 13.5 ns is
neither the pool nor the conditional but the cell's overhead: with 4, 8, 16, 32 words a cell a
kept word costs 31.5, 20.8, 14.8, 10.8 ns, about 85 ns per visited cell, of which computing the
neighbour rows was a quarter (now a per-slot table, ``nslot``, filled at each call, and
branch-free bounds). Of the move's 40 ns, neither the updates, nor the patch, nor the divisions,
nor breaking the chain through the next word's total (its patch computed, not used) saved more
than 5-10% each; the draw did: computing it and discarding the result cost 2/3 of using it
(56 -> 49.5 ns; 36.8 without it), so it is the depth of each word's dependency chain, which the
out-of-order window (a word is roughly 150 instructions) does not hide, not a loop-carried chain.
Hence :func:`_resample_cell32`: constant 32 lanes in one flat scratch, the conditional and its
four block sums as 8-lane vectors, a draw that counts comparisons against the running block
sums and then the running sums inside the block (no branches, no loop), a float32 uniform
(shorter conversions on the chain). A/B in the bench's protocol (fresh state, 20 sweeps or as
many realtime resamples, 3 seeds x 5 interleaved rounds, ratio of the fastest rounds; ns per
resample in docs/topics.md): K = 32 sweeps 1.06-1.16x, realtime 1.05-1.18x, K = 100 (the general
kernel, with the new neighbour rows) 0.99-1.07x. Tried on top and reverted (converged state,
uniform / planted50 / planted): full running sums of all 32 lanes per word, the draw two
comparison counts (the scan costs every word, keeps included: 1.02 / 0.92 / 0.87), the four
in-block running sums computed before the block is known (0.94-0.97), block-wide vector stores
for the patch (0.88 / 0.93 / 0.90), 1/(n_k + 1 + βV) kept off the division (1.02 / 0.96 /
0.92), no zero-division checks (``error_model="numpy"``, 0.94-0.97), unsigned scratch indices
(0.94), flat 32-stride views of the counts with n_k as float32 (+-4%), three unrolled prefetch
hints per 32-wide row (+-3%).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ._kernels import (BLOCK, LANES, SC_IDF, SC_IMF, SC_MA, SC_P, SC_SIZE, lanes_dense, lanes_draw, lanes_patch,
                       padded_topics, prefetch as _prefetch, prefetch_row as _prefetch_row, xorshift, xorshift24)

#: neighbour rows are summed this many at a time (one pass over the pool each)
GROUP = 6
#: cells picked at a time
PICK_BATCH = 64
_NO_LIMIT = 1 << 62
#: words ahead whose topic-word rows are prefetched
AHEAD = 3


class GibbsState(NamedTuple):
    """Everything a sampler reads and updates (the arrays are the model's, updated in place).

    Layout as in :mod:`._kernels`. Scratch: ``ma`` (pool + α), ``idf`` (1/D_k, zero for dead
    topics), ``imf`` (1/(D_k - 1)) float32 (Kp,); ``p`` float32 (2, Kp) the conditionals of this
    and the next word; ``rows`` int64 (2, n) the neighbour rows of this and the next cell (missing
    ones the zero row), n the offsets rounded up to whole ``GROUP``; ``perm`` int64 (S,) the
    sweeps' slot order; ``picks`` int64 (2, ``PICK_BATCH``) a batch of picked (slot, cell);
    ``sc`` float32 (``SC_SIZE``,) the 32-lane kernel's flat scratch (:mod:`._kernels`);
    ``nslot`` int64 (S, n) per slot and neighbour offset the first histogram row of the
    neighbour's slot, -1 where that slot is outside the window.
    """

    words_w: np.ndarray
    words_z: np.ndarray
    cell_start: np.ndarray
    slot_time: np.ndarray
    nonempty: np.ndarray
    n_nonempty: np.ndarray
    hist: np.ndarray
    nwk: np.ndarray
    nk: np.ndarray
    active_k: np.ndarray
    offsets: np.ndarray
    rng: np.ndarray
    ma: np.ndarray
    p: np.ndarray
    idf: np.ndarray
    imf: np.ndarray
    rows: np.ndarray
    perm: np.ndarray
    picks: np.ndarray
    sc: np.ndarray
    nslot: np.ndarray
    alpha: float
    beta: float
    beta_v: float
    g_sigma: float
    new_topic_weight: float
    n_rows: int
    n_cols: int


def new_scratch(n_topics: int, n_offsets: int, n_slots: int, width: int | None = None) -> tuple[np.ndarray, ...]:
    """Scratch arrays of :class:`GibbsState`, from ``ma`` to ``nslot``; ``width`` the padded topic
    count Kp of the model's arrays (default :func:`padded_topics`)."""
    kp = padded_topics(n_topics) if width is None else int(width)
    n_rows = max(-(-n_offsets // GROUP), 1) * GROUP
    ma, idf, imf = (np.zeros(kp, np.float32) for _ in range(3))
    return (ma, np.zeros((2, kp), np.float32), idf, imf, np.zeros((2, n_rows), np.int64), np.zeros(n_slots, np.int64),
            np.zeros((2, PICK_BATCH), np.int64), np.zeros(SC_SIZE, np.float32), np.zeros((n_slots, n_rows), np.int64))


@njit(cache=True, inline="always")
def reciprocals(st):
    """Fill ``idf`` and ``imf`` from ``nk`` (zero for the topics not yet live), their copies in
    ``sc`` (32 lanes), and the neighbour slot table ``nslot``."""
    ka = st.active_k[0]
    st.idf[:] = 0.0
    st.imf[:] = 0.0
    for k in range(ka):
        st.idf[k] = 1.0 / (st.nk[k] + st.beta_v)
        st.imf[k] = 1.0 / (max(st.nk[k] - 1.0, 0.0) + st.beta_v)
    if st.idf.shape[0] == LANES:
        for k in range(LANES):
            st.sc[SC_IDF + k] = st.idf[k]
            st.sc[SC_IMF + k] = st.imf[k]
    n_slots = st.slot_time.shape[0]
    n_cells = st.cell_start.shape[1] - 1
    for s in range(n_slots):
        t = st.slot_time[s]
        for j in range(st.nslot.shape[1]):
            base = -1
            if j < st.offsets.shape[0] and t >= 0:
                dt = st.offsets[j, 0]
                s2 = (s + dt) % n_slots
                if t + dt >= 0 and st.slot_time[s2] == t + dt:
                    base = s2 * n_cells
            st.nslot[s, j] = base


@njit(cache=True, inline="always")
def _pool_rows(st, slot, cell, b):
    """Histogram rows of the neighbours of ``(slot, cell)`` into ``rows[b]`` and prefetch them."""
    rows = st.rows
    n_cells = st.cell_start.shape[1] - 1
    zero_row = st.hist.shape[0] - 1
    y = cell // st.n_cols
    xc = cell - y * st.n_cols
    n_off = st.offsets.shape[0]
    for j in range(rows.shape[1]):
        row = zero_row
        if j < n_off:  # branch-free: edge cells are common
            base = st.nslot[slot, j]
            xx = xc + st.offsets[j, 1]
            yy = y + st.offsets[j, 2]
            inside = (np.uint64(xx) < np.uint64(st.n_cols)) & (np.uint64(yy) < np.uint64(st.n_rows)) & (base >= 0)
            row = base + yy * st.n_cols + xx if inside else zero_row
        rows[b, j] = row
        _prefetch_row(st.hist, row)
    _prefetch_row(st.hist, slot * n_cells + cell)


@njit(cache=True, inline="always")
def _pool_into(st, own, b, out, off, n, a32, g32):
    """The pool with its prior, ``out[off:off + n] = hist[own] + alpha + g_sigma * sum of the
    neighbours' rows`` (``rows[b]``), ``GROUP`` rows a pass."""
    hist = st.hist
    for g in range(0, st.rows.shape[1], GROUP):
        r0 = st.rows[b, g]
        r1 = st.rows[b, g + 1]
        r2 = st.rows[b, g + 2]
        r3 = st.rows[b, g + 3]
        r4 = st.rows[b, g + 4]
        r5 = st.rows[b, g + 5]
        if g == 0:
            for k in range(n):
                out[off + k] = hist[own, k] + a32 + g32 * (
                    (hist[r0, k] + hist[r1, k]) + (hist[r2, k] + hist[r3, k]) + (hist[r4, k] + hist[r5, k]))
        else:
            for k in range(n):
                out[off + k] += g32 * (
                    (hist[r0, k] + hist[r1, k]) + (hist[r2, k] + hist[r3, k]) + (hist[r4, k] + hist[r5, k]))


@njit(cache=True, inline="always")
def _move(st, su, i, own_u, w, z, znew):
    """Word ``i`` of slot ``su`` (word type ``w``) moves from topic ``z`` to ``znew``: its label and
    the counts (the cell's histogram row ``own_u``, n_kw, n_k). Returns ``znew`` as uint64."""
    st.words_z[su, i] = znew
    zn = np.uint64(znew)
    st.hist[own_u, z] -= np.float32(1.0)
    st.hist[own_u, zn] += np.float32(1.0)
    st.nwk[w, z] -= 1
    st.nwk[w, zn] += 1
    st.nk[z] -= 1.0
    st.nk[zn] += 1.0
    return zn


@njit(cache=True, inline="always")
def _dense(nwk, ma, idf, w, p, row, n_live, b32):
    """Conditional of word ``w`` (its removal not applied) into ``p[row, :n_live]``; returns its sum."""
    tot = np.float32(0.0)
    for k in range(n_live):
        v = (np.float32(nwk[w, k]) + b32) * ma[k] * idf[k]
        p[row, k] = v
        tot += v
    return tot


@njit(cache=True, inline="always")
def _block_prefix(p, b0, u):
    """Sum of the ``BLOCK`` (8) entries ``p[b0:b0 + 8]`` and how many of their running sums are <= u."""
    s01 = p[b0] + p[b0 + 1]
    s23 = p[b0 + 2] + p[b0 + 3]
    s45 = p[b0 + 4] + p[b0 + 5]
    s67 = p[b0 + 6] + p[b0 + 7]
    s03 = s01 + s23
    s47 = s45 + s67
    c = 1 if p[b0] <= u else 0
    c += 1 if s01 <= u else 0
    c += 1 if s01 + p[b0 + 2] <= u else 0
    c += 1 if s03 <= u else 0
    c += 1 if s03 + p[b0 + 4] <= u else 0
    c += 1 if s03 + s45 <= u else 0
    c += 1 if s03 + (s45 + p[b0 + 6]) <= u else 0
    c += 1 if s03 + s47 <= u else 0
    return s03 + s47, c


@njit(cache=True, inline="always")
def _resample_cell(st, slot, cell, b, x):
    """Resample every word of ``(slot, cell)`` once, its neighbour rows in ``rows[b]``.

    ``x`` is the xorshift64* state; returns it advanced.
    """
    nwk = st.nwk
    nk = st.nk
    ma = st.ma
    p = st.p
    idf = st.idf
    imf = st.imf
    K = nk.shape[0]
    KP = ma.shape[0]
    a32 = np.float32(st.alpha)
    b32 = np.float32(st.beta)
    g32 = np.float32(st.g_sigma)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    beta_v = st.beta_v
    new_w = st.new_topic_weight
    n_cells = st.cell_start.shape[1] - 1
    own = slot * n_cells + cell
    # ---- the pool with its prior: own histogram + g_sigma * neighbours' + alpha
    _pool_into(st, own, b, ma, 0, KP, a32, g32)
    # ---- resample each word of the cell, software-pipelined: the conditional of the next word
    # is computed before this word's draw (so a mispredicted keep/move branch does not discard
    # it), then patched at the two topics this word's move changed -- still exact sequential Gibbs
    ka = st.active_k[0]
    n_live = (ka + BLOCK - 1) // BLOCK * BLOCK
    grow = new_w > 0.0 and ka < K
    cap = st.words_w.shape[1]
    # unsigned indices: numba skips the negative-index wraparound (about 5% of the word loop)
    su = np.uint64(slot)
    own_u = np.uint64(own)
    start = st.cell_start[slot, cell]
    end = st.cell_start[slot, cell + 1]
    cur = np.uint64(0)
    tot_c = _dense(nwk, ma, idf, np.uint32(st.words_w[su, np.uint64(start)]), p, cur, n_live, b32)
    for i_ in range(start, end):
        i = np.uint64(i_)
        nxt = np.uint64(1) - cur
        _prefetch_row(nwk, st.words_w[su, np.uint64(min(i_ + AHEAD, cap - 1))])
        w = np.uint32(st.words_w[su, i])
        z = np.uint32(st.words_z[su, i])
        w1 = np.uint32(st.words_w[su, np.uint64(min(i_ + 1, cap - 1))])
        tot_n = _dense(nwk, ma, idf, w1, p, nxt, n_live, b32) if i_ + 1 < end else zero
        n_live_next = n_live
        # the word's removal from z is applied to p[z] and the total only, and stored only if
        # the word moves, so the common case of a word keeping its topic stores nothing
        c_rm = np.float32(nwk[w, z] - 1)
        m_rm = ma[z] - one
        inv_rm = imf[z]
        pz = (c_rm + b32) * m_rm * inv_rm
        tot = tot_c + (pz - p[cur, z])  # float32 cancellation: below 1e-5 relative, far below MC noise
        tot_c = tot_n
        cur = nxt
        x, u = xorshift(x)
        u *= float(tot) + (new_w if grow else 0.0)
        # intervals in the order: z, the other live topics, the new topic
        if u < pz:
            continue  # the state is exactly as before
        u -= pz
        pc = p[np.uint64(1) - cur]
        if grow and u >= tot - pz:
            znew = ka
            ka += 1
            st.active_k[0] = ka
            n_live = (ka + BLOCK - 1) // BLOCK * BLOCK
            grow = ka < K
            ma[znew] = a32  # an unused topic is in no cell
            idf[znew] = 1.0 / (nk[znew] + beta_v)
            imf[znew] = 1.0 / (max(nk[znew] - 1.0, 0.0) + beta_v)
        else:
            # the running sums below u: whole blocks first, then a branch-free count inside the
            # chosen one; sums as trees (a chain of 8 float adds was the draw's critical path)
            pc[z] = zero
            uf = np.float32(u)
            b0 = 0
            while True:
                bs, c = _block_prefix(pc, b0, uf)
                if uf < bs or b0 + BLOCK >= n_live:
                    break
                uf -= bs
                b0 += BLOCK
            k = b0 + min(c, BLOCK - 1)
            while k > 0 and pc[k] == zero:  # rounding past the end: back to a topic with mass
                k -= 1
            if pc[k] == zero:  # only topic z has mass
                continue
            znew = k
        zn = _move(st, su, i, own_u, w, z, znew)
        ma[z] = m_rm
        ma[zn] += one
        idf[z] = inv_rm
        imf[z] = 1.0 / (max(nk[z] - 1.0, 0.0) + beta_v)
        imf[zn] = idf[zn]
        idf[zn] = 1.0 / (nk[zn] + beta_v)
        if i_ + 1 < end and znew >= n_live_next:
            tot_c = _dense(nwk, ma, idf, w1, p, cur, n_live, b32)  # a new topic in a new block
        elif i_ + 1 < end:
            # the next word's conditional at the two changed topics
            pn = p[cur]
            v = (np.float32(nwk[w1, z]) + b32) * ma[z] * idf[z]
            tot_c += v - pn[z]
            pn[z] = v
            v = (np.float32(nwk[w1, zn]) + b32) * ma[zn] * idf[zn]
            tot_c += v - pn[zn]
            pn[zn] = v
    return x


@njit(cache=True, inline="always")
def _resample_cell32(st, slot, cell, b, x):
    """:func:`_resample_cell` for 32 topic lanes (Kp = ``LANES``): the pool, 1/D and 1/(D - 1) in
    the flat scratch ``sc``, the conditional as four 8-lane vectors (:func:`._kernels.lanes_dense`),
    a branch-free draw (:func:`._kernels.lanes_draw`) and a float32 uniform. Same chain."""
    nwk = st.nwk
    nk = st.nk
    sc = st.sc
    K = nk.shape[0]
    a32 = np.float32(st.alpha)
    b32 = np.float32(st.beta)
    g32 = np.float32(st.g_sigma)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    beta_v = st.beta_v
    nw32 = np.float32(st.new_topic_weight)
    n_cells = st.cell_start.shape[1] - 1
    own = slot * n_cells + cell
    _pool_into(st, own, b, sc, SC_MA, LANES, a32, g32)
    ka = st.active_k[0]
    grow = nw32 > zero and ka < K
    cap = st.words_w.shape[1]
    su = np.uint64(slot)
    own_u = np.uint64(own)
    start = st.cell_start[slot, cell]
    end = st.cell_start[slot, cell + 1]
    cur = np.uint64(0)
    tot_c = lanes_dense(nwk, np.uint32(st.words_w[su, np.uint64(start)]), sc, cur, b32)
    for i_ in range(start, end):
        i = np.uint64(i_)
        nxt = np.uint64(1) - cur
        _prefetch_row(nwk, st.words_w[su, np.uint64(min(i_ + AHEAD, cap - 1))])
        w = np.uint32(st.words_w[su, i])
        z = np.uint32(st.words_z[su, i])
        w1 = np.uint32(st.words_w[su, np.uint64(min(i_ + 1, cap - 1))])
        tot_n = lanes_dense(nwk, w1, sc, nxt, b32) if i_ + 1 < end else zero
        c_rm = np.float32(nwk[w, z] - 1)
        m_rm = sc[SC_MA + z] - one
        inv_rm = sc[SC_IMF + z]
        pz = (c_rm + b32) * m_rm * inv_rm
        pz_old = sc[SC_P + LANES * cur + z]
        tot = tot_c + (pz - pz_old)
        tot_c = tot_n
        row = cur
        cur = nxt
        x, u = xorshift24(x)
        u *= tot + (nw32 if grow else zero)
        if u < pz:
            continue  # the state is exactly as before
        u -= pz
        if grow and u >= tot - pz:
            znew = ka
            ka += 1
            st.active_k[0] = ka
            grow = ka < K
            sc[SC_MA + znew] = a32  # an unused topic is in no cell
            sc[SC_IDF + znew] = 1.0 / (nk[znew] + beta_v)
            sc[SC_IMF + znew] = 1.0 / (max(nk[znew] - 1.0, 0.0) + beta_v)
        else:
            k = lanes_draw(sc, row, z, pz_old, u)
            p0 = SC_P + LANES * row
            while k > 0 and (sc[p0 + k] == zero or k == z):  # rounding: back to a topic with mass
                k -= 1
            if sc[p0 + k] == zero or k == z:  # only topic z has mass
                continue
            znew = k
        zn = _move(st, su, i, own_u, w, z, znew)
        sc[SC_MA + z] = m_rm
        m_zn = sc[SC_MA + zn] + one
        sc[SC_MA + zn] = m_zn
        sc[SC_IDF + z] = inv_rm
        sc[SC_IMF + z] = 1.0 / (max(nk[z] - 1.0, 0.0) + beta_v)
        i_zn = np.float32(1.0 / (nk[zn] + beta_v))
        sc[SC_IMF + zn] = sc[SC_IDF + zn]
        sc[SC_IDF + zn] = i_zn
        if i_ + 1 < end:  # the next word's conditional at the two changed topics
            vz = (np.float32(nwk[w1, z]) + b32) * m_rm * inv_rm
            vzn = (np.float32(nwk[w1, zn]) + b32) * m_zn * i_zn
            tot_c += lanes_patch(sc, cur, z, vz, zn, vzn)
    return x


@njit(cache=True, inline="always")
def _refine_picks(st, n_p, x, done, n_words):
    """Refine the cells ``picks[:, :n_p]`` in order until ``done`` reaches ``n_words``.

    Each cell's data is fetched in stages ahead of its visit: its word range three picks ahead,
    its words two, its pool rows and its first words' topic-word rows one (unfetched, the chain
    of dependent cache misses of a random cell cost a quarter of the time). Returns (x, done).
    """
    picks = st.picks
    b = 0
    _pool_rows(st, picks[0, 0], picks[1, 0], b)
    for j in range(n_p):
        if j + 3 < n_p:
            _prefetch(st.cell_start, picks[0, j + 3], picks[1, j + 3])
        if j + 2 < n_p:
            s2 = picks[0, j + 2]
            i2 = st.cell_start[s2, picks[1, j + 2]]
            _prefetch(st.words_w, s2, i2)
            _prefetch(st.words_z, s2, i2)
        if j + 1 < n_p:
            s1 = picks[0, j + 1]
            c1 = picks[1, j + 1]
            _pool_rows(st, s1, c1, 1 - b)
            i1 = st.cell_start[s1, c1]
            for i in range(i1, min(i1 + AHEAD, st.cell_start[s1, c1 + 1])):
                _prefetch_row(st.nwk, st.words_w[s1, i])
        slot = picks[0, j]
        cell = picks[1, j]
        if st.nwk.shape[1] == LANES:
            x = _resample_cell32(st, slot, cell, b, x)
        else:
            x = _resample_cell(st, slot, cell, b, x)
        done += st.cell_start[slot, cell + 1] - st.cell_start[slot, cell]
        b = 1 - b
        if done >= n_words:
            break
    return x, done


@njit(cache=True, fastmath=True, _nrt=False)
def refine_sweeps(st, order_slots, n_sweeps):
    """``n_sweeps`` sweeps over every non-empty cell of ``order_slots``; returns the words resampled.

    Each sweep visits the slots in a fresh random order and the cells of each slot in a fresh
    random order (a fixed raster order drags topics along the scan direction and mixes worse).
    """
    reciprocals(st)
    x = st.rng[0]
    n_order = order_slots.shape[0]
    perm = st.perm
    picks = st.picks
    for j in range(n_order):
        perm[j] = order_slots[j]
    done = 0
    for _ in range(n_sweeps):
        for j in range(n_order - 1, 0, -1):
            x, u = xorshift(x)
            jj = min(int(u * (j + 1)), j)
            tmp = perm[j]
            perm[j] = perm[jj]
            perm[jj] = tmp
        for j in range(n_order):
            sj = perm[j]
            for q in range(st.n_nonempty[sj] - 1, 0, -1):
                x, u = xorshift(x)
                jj = min(int(u * (q + 1)), q)
                tc = st.nonempty[sj, q]
                st.nonempty[sj, q] = st.nonempty[sj, jj]
                st.nonempty[sj, jj] = tc
        j = 0
        q = 0
        while True:
            n_p = 0
            while n_p < picks.shape[1] and j < n_order:
                if q >= st.n_nonempty[perm[j]]:
                    j += 1
                    q = 0
                    continue
                picks[0, n_p] = perm[j]
                picks[1, n_p] = st.nonempty[perm[j], q]
                q += 1
                n_p += 1
            if n_p == 0:
                break
            x, done = _refine_picks(st, n_p, x, done, _NO_LIMIT)
    st.rng[0] = x
    return done


@njit(cache=True, inline="always")
def _realtime_pick(st, order_slots, x):
    """ROST's realtime pick: with probability 0.5 the newest slot (``order_slots[-1]``), else a
    history slot with density ∝ rank in ``order_slots[:-1]`` (oldest first); then a random
    non-empty cell of it. Returns (slot, cell or -1 when the slot is empty, x)."""
    n_hist = order_slots.shape[0] - 1
    x, u0 = xorshift(x)
    if n_hist == 0 or u0 < 0.5:
        slot = order_slots[n_hist]
    else:
        x, u1 = xorshift(x)
        slot = order_slots[min(int(np.sqrt(u1) * n_hist), n_hist - 1)]
    ne = st.n_nonempty[slot]
    if ne == 0:
        return slot, -1, x
    x, u2 = xorshift(x)
    return slot, st.nonempty[slot, min(int(u2 * ne), ne - 1)], x


@njit(cache=True, fastmath=True, _nrt=False)
def refine_realtime(st, order_slots, n_words):
    """ROST's realtime schedule until at least ``n_words`` words were resampled (see
    :func:`_realtime_pick`); returns the words resampled. The picks do not depend on the state,
    so they are drawn a batch at a time."""
    reciprocals(st)
    x = st.rng[0]
    picks = st.picks
    done = 0
    misses = 0
    while done < n_words and misses <= 1000:
        n_p = 0
        while n_p < picks.shape[1] and misses <= 1000:
            slot, cell, x = _realtime_pick(st, order_slots, x)
            if cell < 0:
                misses += 1
                continue
            picks[0, n_p] = slot
            picks[1, n_p] = cell
            n_p += 1
        if n_p:
            x, done = _refine_picks(st, n_p, x, done, n_words)
    st.rng[0] = x
    return done
