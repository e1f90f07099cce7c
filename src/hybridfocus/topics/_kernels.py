"""numba kernels of the spatiotemporal topic model.

State layout (all arrays owned by :class:`~hybridfocus.topics.SpatioTemporalTopicModel`):

- ``nwk`` int32 (V, K): topic-word counts; ``nz_topics`` int16 (V, K) / ``nz_len`` int32 (V,) list
  each word's topics with a non-zero count, ``nz_pos`` int16 (V, K) is a topic's place in that
  list (-1 when absent).
- ``nk`` float64 (K,): topic totals (without prior); ``inv_denom`` float64 (K,) = 1 / (nk + βV)
  and ``inv_minus`` = 1 / (nk - 1 + βV), cached so that redrawing a word's topic needs no division.
- ``words_w`` / ``words_z`` int32 (S, cap): word ids / topic labels of each slot, grouped
  by cell; ``cell_start`` int32 (S, R*C + 1) delimits each cell's words.
- ``slot_time`` int64 (S,): temporal index held by each slot, -1 when empty.
- ``nonempty`` int32 (S, R*C) / ``n_nonempty`` int32 (S,): cells of each slot that hold words.
- ``rng`` uint64 (1,): xorshift64* state, advanced in place.

The refine window is a ring of S temporal slots of R*C spatial cells each; cell topic
counts are not stored but gathered from the labels when needed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

BLOCK = 16
_MULT = np.uint64(0x2545F4914F6CDD1D)
_S12 = np.uint64(12)
_S25 = np.uint64(25)
_S27 = np.uint64(27)
_S11 = np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0


def new_scratch(n_topics: int) -> tuple[np.ndarray, ...]:
    """Work arrays of the refine kernels: pool m, its topic list (one spare slot for the
    branch-free insertion) and positions, word bucket."""
    return (np.zeros(n_topics), np.zeros(n_topics + 1, np.int64), np.full(n_topics, -1, np.int64),
            np.zeros(n_topics))


def n_blocks(n_topics: int) -> int:
    return (n_topics + BLOCK - 1) // BLOCK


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
def refine(mode, n_work, order_slots, words_w, words_z, cell_start, slot_time, nonempty, n_nonempty,
           nwk, nz_topics, nz_len, nz_pos, nk, inv_denom, inv_minus, s_blocks, active_k, offsets_txy, g_sigma, alpha, beta,
           beta_v, new_topic_weight, n_rows, n_cols, rng, m, mnz, mpos, qv):
    """Collapsed Gibbs refinement: visit cells and resample every word of each visited cell.

    ``mode`` 0 (systematic): ``n_work`` sweeps over every non-empty cell of ``order_slots``, in
    a fresh random order each sweep.
    ``mode`` 1 (ROST's realtime schedule): until at least ``n_work`` words were resampled,
    each pick is, with probability 0.5, a random non-empty cell of the newest slot
    (``order_slots[-1]``), else of a history slot drawn with a triangular bias toward recent
    ones (density ∝ rank in ``order_slots[:-1]``, oldest first).

    Conditional (DESIGN.md): p(k) ∝ (n_kw + β) / (n_k + βV) · (n_{N(c),k} + α), split as in
    SparseLDA into three buckets with D_k = n_k + βV and the pooled counts m_k:

    - word bucket ``n_kw (m_k + α) / D_k`` over the word's non-zero topics (``nz_topics``);
    - neighbourhood bucket ``β m_k / D_k`` over the topics present in the neighbourhood;
    - smoothing bucket ``αβ / D_k`` over all live topics, held in global block sums.

    The pool m (own counts + g_sigma · neighbours') is gathered once per visit from the
    neighbourhood's topic labels: while a cell is refined only its own counts change and the
    pool follows them, so nothing is stale (exact sequential Gibbs). With topic growth only
    ``active_k[0]`` topics are live and the next unused topic has weight ``new_topic_weight``.
    Everything is inlined by hand: calls with array arguments cost reference counting.

    Returns the number of words resampled.
    """
    K = nk.shape[0]
    n_slots = slot_time.shape[0]
    ka = active_k[0]
    nb = s_blocks.shape[0]
    alpha_beta = alpha * beta
    inv_beta = 1.0 / beta
    for b in range(nb):
        acc = 0.0
        for k in range(b * BLOCK, min(b * BLOCK + BLOCK, ka)):
            acc += alpha_beta * inv_denom[k]
        s_blocks[b] = acc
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
        # ---- gather the pooled neighbourhood counts
        t = slot_time[slot]
        y = cell // n_cols
        xc = cell - y * n_cols
        n_m = 0
        # branch-free list insertion: the gathered topics are unpredictable
        for i in range(start, end):
            zz = words_z[slot, i]
            pz = mpos[zz]
            isnew = pz < 0
            mnz[n_m] = zz
            mpos[zz] = n_m if isnew else pz
            n_m += 1 if isnew else 0
            m[zz] += 1.0
        for jn in range(offsets_txy.shape[0]):
            tt = t + offsets_txy[jn, 0]
            xx = xc + offsets_txy[jn, 1]
            yy = y + offsets_txy[jn, 2]
            if xx < 0 or yy < 0 or xx >= n_cols or yy >= n_rows or tt < 0:
                continue
            s2 = tt % n_slots
            if slot_time[s2] != tt:
                continue
            c2 = yy * n_cols + xx
            for i in range(cell_start[s2, c2], cell_start[s2, c2 + 1]):
                zz = words_z[s2, i]
                pz = mpos[zz]
                isnew = pz < 0
                mnz[n_m] = zz
                mpos[zz] = n_m if isnew else pz
                n_m += 1 if isnew else 0
                m[zz] += g_sigma
        # neighbourhood-bucket mass, kept up to date below as m and D change
        r_run = 0.0
        for jr in range(n_m):
            k = mnz[jr]
            r_run += m[k] * inv_denom[k]
        r_run *= beta
        # ---- resample each word of the cell
        for i in range(start, end):
            w = words_w[slot, i]
            z = words_z[slot, i]
            # The word's removal is deferred: its effect on z's entries is applied in registers
            # (m_rm, inv_rm, c_rm) and written only if the word moves to another topic, so the
            # common case of a word keeping its topic stores nothing and the next word does not
            # wait on store-to-load forwarding.
            m_old = m[z]
            m_rm = m_old - 1.0
            inv_old = inv_denom[z]
            inv_rm = inv_minus[z]
            c_rm = nwk[w, z] - 1
            bz = z // BLOCK
            # word bucket over the word's topics
            q = 0.0
            nl = nz_len[w]
            for jq in range(nl):
                k = nz_topics[w, jq]
                isz = k == z
                v = ((c_rm if isz else nwk[w, k]) * ((m_rm if isz else m[k]) + alpha)
                     * (inv_rm if isz else inv_denom[k]))
                qv[jq] = v
                q += v
            r = max(r_run + beta * (m_rm * inv_rm - m_old * inv_old), 0.0)
            dz = alpha_beta * (inv_rm - inv_old)
            sm = dz
            for b in range(nb):
                sm += s_blocks[b]
            grow = new_topic_weight > 0.0 and ka < K
            gw = new_topic_weight if grow else 0.0
            x ^= x >> _S12
            x ^= x << _S25
            x ^= x >> _S27
            u = float((x * _MULT) >> _S11) * _INV53 * (q + r + sm + gw)
            if u < q:
                jq = 0
                while jq < nl - 1 and u >= qv[jq]:
                    u -= qv[jq]
                    jq += 1
                znew = np.int64(nz_topics[w, jq])
            elif u < q + r and n_m > 0:
                u = (u - q) * inv_beta
                jr = 0
                k = mnz[0]
                while jr < n_m - 1:
                    v = (m_rm * inv_rm) if k == z else (m[k] * inv_denom[k])
                    if u < v:
                        break
                    u -= v
                    jr += 1
                    k = mnz[jr]
                znew = k
            elif u < q + r + sm or not grow:
                u = max(u - q - r, 0.0)
                b = 0
                while b < nb - 1:
                    bs = s_blocks[b] + (dz if b == bz else 0.0)
                    if u < bs:
                        break
                    u -= bs
                    b += 1
                znew = b * BLOCK
                kend = min(znew + BLOCK, ka) - 1
                while znew < kend:
                    v = alpha_beta * (inv_rm if znew == z else inv_denom[znew])
                    if u < v:
                        break
                    u -= v
                    znew += 1
            else:
                znew = np.int64(ka)
                ka += 1
                active_k[0] = ka
                s_blocks[znew // BLOCK] += alpha_beta * inv_denom[znew]
            if znew == z:
                continue  # the state is exactly as before
            # apply the removal from z
            words_z[slot, i] = znew
            m[z] = m_rm
            if m_rm <= 1e-9:
                m[z] = 0.0
                jp = mpos[z]
                n_m -= 1
                kl = mnz[n_m]
                mnz[jp] = kl
                mpos[kl] = jp
                mpos[z] = -1
            nk[z] -= 1.0
            inv_denom[z] = inv_rm
            inv_minus[z] = 1.0 / (max(nk[z] - 1.0, 0.0) + beta_v)
            s_blocks[bz] += dz
            nwk[w, z] = c_rm
            if c_rm == 0:
                jp = nz_pos[w, z]
                last = nz_len[w] - 1
                kl = nz_topics[w, last]
                nz_topics[w, jp] = kl
                nz_pos[w, kl] = jp
                nz_pos[w, z] = -1
                nz_len[w] = last
            # add to znew
            if mpos[znew] < 0:
                mpos[znew] = n_m
                mnz[n_m] = znew
                n_m += 1
            m_before = m[znew]
            m[znew] = m_before + 1.0
            nk[znew] += 1.0
            d_new = 1.0 / (nk[znew] + beta_v)
            r_run = r + beta * ((m_before + 1.0) * d_new - m_before * inv_denom[znew])
            s_blocks[znew // BLOCK] += alpha_beta * (d_new - inv_denom[znew])
            inv_minus[znew] = inv_denom[znew]
            inv_denom[znew] = d_new
            c = nwk[w, znew]
            if c == 0:
                jp = nz_len[w]
                nz_topics[w, jp] = znew
                nz_pos[w, znew] = jp
                nz_len[w] = jp + 1
            nwk[w, znew] = c + 1
            # keep the word's topic list roughly sorted by count (one bubble step), so that
            # the word-bucket scan usually stops at its first entry
            jp = nz_pos[w, znew]
            if jp > 0:
                kp = nz_topics[w, jp - 1]
                if nwk[w, kp] < c + 1:
                    nz_topics[w, jp - 1] = znew
                    nz_topics[w, jp] = kp
                    nz_pos[w, znew] = jp - 1
                    nz_pos[w, kp] = jp
        for jr in range(n_m):
            k = mnz[jr]
            m[k] = 0.0
            mpos[k] = -1
        done += end - start
    rng[0] = x
    return done


@njit(cache=True)
def add_words(slot, words_w, words_z, start, stop, nwk, nz_topics, nz_len, nz_pos, nk, inv_denom, inv_minus,
              active_k, beta_v, rng):
    """Give words ``start:stop`` of ``slot`` random topics among the active ones and count them."""
    ka = active_k[0]
    for i in range(start, stop):
        z = rand_below(rng, ka)
        words_z[slot, i] = z
        w = words_w[slot, i]
        c = nwk[w, z]
        if c == 0:
            j = nz_len[w]
            nz_topics[w, j] = z
            nz_pos[w, z] = j
            nz_len[w] = j + 1
        nwk[w, z] = c + 1
        nk[z] += 1.0
    for k in range(nk.shape[0]):
        inv_denom[k] = 1.0 / (nk[k] + beta_v)
        inv_minus[k] = 1.0 / (max(nk[k] - 1.0, 0.0) + beta_v)


@njit(cache=True)
def slot_cell_counts(slot, words_z, cell_start, out):
    """Topic counts of every cell of a slot from its labels: out float64 (R*C, K)."""
    out[:] = 0.0
    for c in range(cell_start.shape[1] - 1):
        for i in range(cell_start[slot, c], cell_start[slot, c + 1]):
            out[c, words_z[slot, i]] += 1.0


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
