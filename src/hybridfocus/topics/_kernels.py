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


@njit(cache=True, inline="always")
def xorshift(x):
    """One xorshift64* step: the next state of ``x`` (uint64) and a float64 uniform in [0, 1)."""
    x ^= x >> _S12
    x ^= x << _S25
    x ^= x >> _S27
    return x, float((x * _MULT) >> _S11) * _INV53


@njit(cache=True, inline="always")
def rand_uniform(rng):
    """Next float64 in [0, 1) from the xorshift64* state ``rng[0]``, advanced in place."""
    x, u = xorshift(rng[0])
    rng[0] = x
    return u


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
