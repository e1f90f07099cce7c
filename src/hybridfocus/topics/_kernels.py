"""numba kernels of the spatiotemporal topic model.

State layout (all arrays owned by :class:`~hybridfocus.topics.SpatioTemporalTopicModel`),
with Kp = K rounded up to whole blocks of ``BLOCK`` topics:

- ``nwk`` int32 (V, Kp): topic-word counts, the padding columns zero.
- ``nk`` float64 (K,): topic totals (without prior).
- ``words_w`` / ``words_z`` int32 (S, cap): word ids / topic labels of each slot, grouped
  by cell; ``cell_start`` int32 (S, R*C + 1) delimits each cell's words.
- ``hist`` float32 (S*R*C + 1, Kp): topic counts of every cell (row ``slot * R*C + cell``), kept
  equal to its labels; the last row stays zero (stands for missing neighbours).
- ``slot_time`` int64 (S,): temporal index held by each slot, -1 when empty.
- ``nonempty`` int32 (S, R*C) / ``n_nonempty`` int32 (S,): cells of each slot that hold words.
- ``rng`` uint64 (1,): xorshift64* state, advanced in place.

The refine window is a ring of S temporal slots of R*C spatial cells each.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

BLOCK = 8
_MULT = np.uint64(0x2545F4914F6CDD1D)
_S12 = np.uint64(12)
_S25 = np.uint64(25)
_S27 = np.uint64(27)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0


def padded_topics(n_topics: int) -> int:
    """K rounded up to whole blocks of ``BLOCK`` topics."""
    return (n_topics + BLOCK - 1) // BLOCK * BLOCK


def new_scratch(n_topics: int) -> tuple[np.ndarray, ...]:
    """Work arrays of :func:`refine`: pool, conditional, 1/D and 1/(D - 1), float32 (Kp,) each."""
    return tuple(np.zeros(padded_topics(n_topics), np.float32) for _ in range(4))


@njit(cache=True, inline="always")
def rand_uniform(rng):
    """Next float64 in [0, 1) from the xorshift64* state ``rng[0]``."""
    x = rng[0]
    x ^= x >> _S12
    x ^= x << _S25
    x ^= x >> _S27
    rng[0] = x
    return float((x * _MULT) >> _S11) * _INV53


@njit(cache=True, inline="always")
def rand_below(rng, n):
    """Uniform integer in [0, n)."""
    i = int(rand_uniform(rng) * n)
    return i if i < n else n - 1


@njit(cache=True)
def pooled_counts(slot, cell, words_z, cell_start, slot_time, offsets_txy, g_sigma, n_rows, n_cols, own, pool):
    """A cell's own topic counts and its pool own + g_sigma * sum(neighbours'), float64 (K,) each.

    ``offsets_txy`` int64 (n, 3): neighbour offsets (dt, dx, dy), excluding (0, 0, 0).
    Neighbours outside the grid or the refine window count as empty.
    """
    n_slots = slot_time.shape[0]
    own[:] = 0.0
    for i in range(cell_start[slot, cell], cell_start[slot, cell + 1]):
        own[words_z[slot, i]] += 1.0
    pool[:] = own
    t = slot_time[slot]
    y = cell // n_cols
    x = cell - y * n_cols
    for j in range(offsets_txy.shape[0]):
        tt = t + offsets_txy[j, 0]
        xx = x + offsets_txy[j, 1]
        yy = y + offsets_txy[j, 2]
        if xx < 0 or yy < 0 or xx >= n_cols or yy >= n_rows or tt < 0:
            continue
        s2 = tt % n_slots
        if slot_time[s2] != tt:
            continue
        c2 = yy * n_cols + xx
        for i in range(cell_start[s2, c2], cell_start[s2, c2 + 1]):
            pool[words_z[s2, i]] += g_sigma


@njit(cache=True, fastmath=True)
def refine(mode, n_work, order_slots, words_w, words_z, cell_start, slot_time, nonempty, n_nonempty, hist, nwk, nk,
           active_k, offsets_txy, g_sigma, alpha, beta, beta_v, new_topic_weight, n_rows, n_cols, rng, ma, p, idf,
           imf):
    """Collapsed Gibbs refinement: visit cells and resample every word of each visited cell.

    ``mode`` 0 (systematic): ``n_work`` sweeps over every non-empty cell of ``order_slots``, in
    a fresh random order each sweep.
    ``mode`` 1 (ROST's realtime schedule): until at least ``n_work`` words were resampled,
    each pick is, with probability 0.5, a random non-empty cell of the newest slot
    (``order_slots[-1]``), else of a history slot drawn with a triangular bias toward recent
    ones (density ∝ rank in ``order_slots[:-1]``, oldest first).

    Conditional (DESIGN.md): p(k) ∝ (n_kw + β) / (n_k + βV) · (n_{N(c),k} + α), computed densely
    in float32 over all live topics (vectorised); the draw tests the word's current topic first
    (in a converged model most words keep it), else searches block sums of ``BLOCK`` topics,
    then inside the chosen block.

    The pool m (own counts + g_sigma · neighbours', rows of ``hist``) is gathered once per visit:
    while a cell is refined only its own counts change and the pool follows them, so nothing is
    stale (exact sequential Gibbs). With topic growth only ``active_k[0]`` topics are live and the
    next unused topic has weight ``new_topic_weight``. Scratch ``ma`` (pool + α), ``p``, ``idf``
    (1/D_k, zero for dead topics) and ``imf`` (1/(D_k - 1)) are float32 (Kp,). Everything is
    inlined by hand: calls with array arguments cost reference counting.

    Returns the number of words resampled.
    """
    K = nk.shape[0]
    KP = ma.shape[0]
    n_slots = slot_time.shape[0]
    ka = active_k[0]
    a32 = np.float32(alpha)
    b32 = np.float32(beta)
    g32 = np.float32(g_sigma)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    idf[:] = 0.0
    imf[:] = 0.0
    for k in range(ka):
        idf[k] = 1.0 / (nk[k] + beta_v)
        imf[k] = 1.0 / (max(nk[k] - 1.0, 0.0) + beta_v)
    n_live = (ka + BLOCK - 1) // BLOCK * BLOCK
    nbr = np.zeros(6, np.int64)
    n_cells = cell_start.shape[1] - 1
    zero_row = hist.shape[0] - 1
    n_off = offsets_txy.shape[0]
    x = rng[0]
    done = 0
    n_order = order_slots.shape[0]
    newest = order_slots[n_order - 1]
    n_hist = n_order - 1
    sweeps_done = 0
    cur_j = 0
    cur_q = 0
    misses = 0
    perm = order_slots.copy()
    reshuffle = mode == 0
    while True:
        # ---- choose the next cell
        if mode == 0:
            if reshuffle:
                # a fresh random visiting order each sweep (slots, then cells within a slot):
                # a fixed raster order drags topics along the scan direction and mixes worse
                reshuffle = False
                for j in range(n_order - 1, 0, -1):
                    x ^= x >> _S12
                    x ^= x << _S25
                    x ^= x >> _S27
                    jj = min(int(float((x * _MULT) >> _S11) * _INV53 * (j + 1)), j)
                    tmp = perm[j]
                    perm[j] = perm[jj]
                    perm[jj] = tmp
                for j in range(n_order):
                    sj = perm[j]
                    for qq in range(n_nonempty[sj] - 1, 0, -1):
                        x ^= x >> _S12
                        x ^= x << _S25
                        x ^= x >> _S27
                        jj = min(int(float((x * _MULT) >> _S11) * _INV53 * (qq + 1)), qq)
                        tc = nonempty[sj, qq]
                        nonempty[sj, qq] = nonempty[sj, jj]
                        nonempty[sj, jj] = tc
            while cur_j < n_order and cur_q >= n_nonempty[perm[cur_j]]:
                cur_j += 1
                cur_q = 0
            if cur_j >= n_order:
                sweeps_done += 1
                cur_j = 0
                cur_q = 0
                reshuffle = True
                if sweeps_done >= n_work:
                    break
                continue
            slot = perm[cur_j]
            cell = nonempty[slot, cur_q]
            cur_q += 1
        else:
            if done >= n_work:
                break
            x ^= x >> _S12
            x ^= x << _S25
            x ^= x >> _S27
            u0 = float((x * _MULT) >> _S11) * _INV53
            if n_hist == 0 or u0 < 0.5:
                slot = newest
            else:
                x ^= x >> _S12
                x ^= x << _S25
                x ^= x >> _S27
                u1 = float((x * _MULT) >> _S11) * _INV53
                r_ = int(math.sqrt(u1) * n_hist)
                slot = order_slots[min(r_, n_hist - 1)]
            ne = n_nonempty[slot]
            if ne == 0:
                misses += 1
                if misses > 1000:
                    break
                continue
            x ^= x >> _S12
            x ^= x << _S25
            x ^= x >> _S27
            u1 = float((x * _MULT) >> _S11) * _INV53
            qi = int(u1 * ne)
            cell = nonempty[slot, min(qi, ne - 1)]
        start = cell_start[slot, cell]
        end = cell_start[slot, cell + 1]
        # ---- the pool with its prior: own histogram + g_sigma * neighbours' + alpha
        t = slot_time[slot]
        y = cell // n_cols
        xc = cell - y * n_cols
        # neighbour rows six at a time, missing ones the zero row, summed in one vector pass
        own = slot * n_cells + cell
        jn = 0
        first = True
        while first or jn < n_off:
            for q in range(6):
                row = zero_row
                if jn < n_off:
                    tt = t + offsets_txy[jn, 0]
                    xx = xc + offsets_txy[jn, 1]
                    yy = y + offsets_txy[jn, 2]
                    jn += 1
                    if xx >= 0 and yy >= 0 and xx < n_cols and yy < n_rows and tt >= 0:
                        s2 = tt % n_slots
                        if slot_time[s2] == tt:
                            row = s2 * n_cells + yy * n_cols + xx
                nbr[q] = row
            r0 = nbr[0]
            r1 = nbr[1]
            r2 = nbr[2]
            r3 = nbr[3]
            r4 = nbr[4]
            r5 = nbr[5]
            if first:
                for k in range(KP):
                    ma[k] = hist[own, k] + a32 + g32 * (
                        (hist[r0, k] + hist[r1, k]) + (hist[r2, k] + hist[r3, k]) + (hist[r4, k] + hist[r5, k]))
            else:
                for k in range(KP):
                    ma[k] += g32 * (
                        (hist[r0, k] + hist[r1, k]) + (hist[r2, k] + hist[r3, k]) + (hist[r4, k] + hist[r5, k]))
            first = False
        # ---- resample each word of the cell
        # unsigned indices: numba skips the negative-index wraparound (about 5% of the word loop)
        su = np.uint64(slot)
        own_u = np.uint64(slot * n_cells + cell)
        for i_ in range(start, end):
            i = np.uint64(i_)
            w = np.uint32(words_w[su, i])
            z = np.uint32(words_z[su, i])
            # the word's removal from z is applied to p[z] and the total only, and stored only if
            # the word moves, so the common case of a word keeping its topic stores nothing
            c_rm = np.float32(nwk[w, z] - 1)
            m_rm = ma[z] - one
            inv_rm = imf[z]
            pz = (c_rm + b32) * m_rm * inv_rm
            tot = zero
            for k in range(n_live):
                v = (np.float32(nwk[w, k]) + b32) * ma[k] * idf[k]
                p[k] = v
                tot += v
            tot += pz - p[z]  # float32 cancellation here: below 1e-5 relative, far below MC noise
            p[z] = pz
            grow = new_topic_weight > 0.0 and ka < K
            x ^= x >> _S12
            x ^= x << _S25
            x ^= x >> _S27
            u = float((x * _MULT) >> _S11) * _INV53 * (float(tot) + (new_topic_weight if grow else 0.0))
            # intervals in the order: z, the other live topics, the new topic
            if u < pz:
                continue  # the state is exactly as before
            u -= pz
            if u < tot - pz or not grow:
                p[z] = zero
                znew = -1
                b0 = 0
                while b0 < n_live:
                    bs = zero
                    for j in range(BLOCK):
                        bs += p[b0 + j]
                    if u < bs or b0 + BLOCK >= n_live:
                        # branch-free inside the block: count the running sums below u
                        acc = zero
                        cnt = 0
                        for j in range(BLOCK):
                            acc += p[b0 + j]
                            cnt += 1 if acc <= u else 0
                        k = b0 + min(cnt, BLOCK - 1)
                        while k > b0 and p[k] == zero:  # rounding past the end: a topic with mass
                            k -= 1
                        if p[k] > zero:
                            znew = k
                            break
                    u -= bs
                    b0 += BLOCK
                if znew < 0:  # only topic z has mass
                    continue
            else:
                znew = ka
                ka += 1
                active_k[0] = ka
                n_live = (ka + BLOCK - 1) // BLOCK * BLOCK
                ma[znew] = a32  # an unused topic is in no cell
                idf[znew] = 1.0 / (nk[znew] + beta_v)
                imf[znew] = 1.0 / (max(nk[znew] - 1.0, 0.0) + beta_v)
            words_z[su, i] = znew
            zn = np.uint64(znew)
            hist[own_u, z] -= one
            hist[own_u, zn] += one
            ma[z] = m_rm
            ma[zn] += one
            nwk[w, z] -= 1
            nwk[w, zn] += 1
            nk[z] -= 1.0
            nk[zn] += 1.0
            idf[z] = inv_rm
            imf[z] = 1.0 / (max(nk[z] - 1.0, 0.0) + beta_v)
            imf[zn] = idf[zn]
            idf[zn] = 1.0 / (nk[zn] + beta_v)
        done += end - start
    rng[0] = x
    return done


@njit(cache=True)
def add_words(slot, words_w, words_z, words_cell, start, stop, n_cells, hist, nwk, nk, active_k, rng):
    """Give words ``start:stop`` of ``slot`` random topics among the active ones and count them."""
    ka = active_k[0]
    for i in range(start, stop):
        z = rand_below(rng, ka)
        words_z[slot, i] = z
        nwk[words_w[slot, i], z] += 1
        nk[z] += 1.0
        hist[slot * n_cells + words_cell[slot, i], z] += 1.0


@njit(cache=True)
def slot_histograms(slot, words_z, cell_start, hist):
    """Rebuild the histogram rows of ``slot`` from its labels."""
    n_cells = cell_start.shape[1] - 1
    for c in range(n_cells):
        row = slot * n_cells + c
        hist[row] = 0.0
        for i in range(cell_start[slot, c], cell_start[slot, c + 1]):
            hist[row, words_z[slot, i]] += 1.0


@njit(cache=True)
def slot_perplexities(slot, words_w, words_z, cell_start, slot_time, nwk, nk, offsets_txy, g_sigma, alpha, beta,
                      beta_v, n_rows, n_cols, with_words, out_topic, out_local, out_cell, out_word, word_logp):
    """Per-cell perplexities of one slot (rostpy semantics, see DESIGN.md).

    ``out_*`` float64 (R*C,) are filled, NaN for empty cells (and the word kinds NaN unless
    ``with_words``): ``topic`` exp(-(1/N_c) sum_i
    log p(z_i)) with p(k) = (n_k + α) / (sum n + Kα); ``local``/``cell``/``word`` the word
    perplexity exp(-(1/N_c) sum_w log sum_k phi_kw theta_k) with theta from the pooled
    neighbourhood, the cell's own counts, or the global weights. ``word_logp`` float64 (cap,)
    receives, per word, log p(w) under the cell's own mixture (for the model perplexity).
    """
    K = nk.shape[0]
    total = 0.0
    for k in range(K):
        total += nk[k]
    log_pk = np.empty(K)
    theta_g = np.empty(K)
    inv_d = np.empty(K)
    for k in range(K):
        pk = (nk[k] + alpha) / (total + K * alpha)
        log_pk[k] = math.log(pk)
        theta_g[k] = pk
        inv_d[k] = 1.0 / (nk[k] + beta_v)
    own = np.empty(K)
    pool = np.empty(K)
    theta_l = np.empty(K)
    theta_c = np.empty(K)
    n_cells = cell_start.shape[1] - 1
    for c in range(n_cells):
        start = cell_start[slot, c]
        end = cell_start[slot, c + 1]
        if end <= start:
            out_topic[c] = np.nan
            out_local[c] = np.nan
            out_cell[c] = np.nan
            out_word[c] = np.nan
            continue
        n = end - start
        # the topic perplexity needs only the cell's own counts; the pool only the word kinds
        pooled_counts(slot, c, words_z, cell_start, slot_time, offsets_txy if with_words else offsets_txy[:0],
                      g_sigma, n_rows, n_cols, own, pool)
        acc = 0.0
        sl = 0.0
        sc = 0.0
        for k in range(K):
            acc += own[k] * log_pk[k]
            sl += pool[k] + alpha
            sc += own[k] + alpha
        out_topic[c] = math.exp(-acc / n)
        if not with_words:
            out_local[c] = np.nan
            out_cell[c] = np.nan
            out_word[c] = np.nan
            continue
        for k in range(K):
            theta_l[k] = (pool[k] + alpha) / sl
            theta_c[k] = (own[k] + alpha) / sc
        ll = 0.0
        lc = 0.0
        lw = 0.0
        for i in range(start, end):
            w = words_w[slot, i]
            pl = 0.0
            pc = 0.0
            pw = 0.0
            for k in range(K):
                phi = (nwk[w, k] + beta) * inv_d[k]
                pl += phi * theta_l[k]
                pc += phi * theta_c[k]
                pw += phi * theta_g[k]
            ll += math.log(pl)
            lc += math.log(pc)
            lw += math.log(pw)
            word_logp[i] = math.log(pc)
        out_local[c] = math.exp(-ll / n)
        out_cell[c] = math.exp(-lc / n)
        out_word[c] = math.exp(-lw / n)
