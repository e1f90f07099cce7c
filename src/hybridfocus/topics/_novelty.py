"""numba kernel of the place-novelty scores (see :meth:`SpatioTemporalTopicModel.perplexity_map`).

A cell of the described frame is compared with what the *same place* held in earlier frames
of the refine window. Frames are registered by their image origins (``origin_px``, the
accumulated ego-motion), so that for a moving camera the earlier cell that showed this place
is found, not the cell at the same image position. The past mixture of a place is

    n_past_k = sum_d w_d sum_{(dy, dx) in 3x3} g(dy, dx) n_k(t - d, y + oy_d + dy, x + ox_d + dx)

with ``g`` = 1 at the centre and ``ring_weight`` around it, ``(ox_d, oy_d)`` the rounded cell
offset of the place in frame t - d, and ``w_d`` the weight of frame t - d. It is smoothed
towards the global topic weights by ``prior_words`` pseudo-counts,
``theta_k = (n_past_k + m p_k) / (sum n_past + m)``, so that a place with no past (it just
came into view) is judged against the whole scene. Two scores per cell:

* ``predictive``: exp(-(1/N_c) sum_i log p(w_i | place)), the perplexity of the cell's words
  under what the place showed before (high: the place did not look like this before), with

      p(w | place) = (c_w + kappa g_w + lambda sum_k phi_kw theta_k) / (sum_w c_w + kappa + lambda),

  ``c_w`` the same weighted sum over the earlier frames' 3x3 cells of the *word* counts (the
  frame weights sum to 1, so ``sum_w c_w`` is the words a frame showed there), ``g_w`` the
  word frequencies of the whole memory (what the scene shows anywhere: a place that just came
  into view is judged against them), ``kappa = scene_prior`` and ``lambda = word_prior``
  (the topic mixture generalises to words the place has not shown;
  the word counts remember the place's own, perhaps rare, words: a sign that is there in every
  frame is predicted by its own words even when no topic is devoted to it);
* ``surprise``: KL(theta_cell || theta_past) in nats, Itti & Baldi's Bayesian surprise
  between the cell's own mixture (after refinement) and the place's past mixture;
* ``predictive_z``: the predictive score as a test statistic. If the N_c words of a cell were
  drawn from p(. | place), their mean code length L = -(1/N_c) sum_i log p(w_i | place) would
  have mean H (the entropy of p(. | place)) and variance (E[log^2 p] - H^2) / N_c, so

      z = (L - H) sqrt(N_c / (E[log^2 p] - H^2)).

  Unlike the perplexity it does not rank a place high because its texture is varied (high H)
  or because it holds few words (a noisy L); both sums run over the whole vocabulary.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._fastlog import log_fast

#: float64 entries (8 MB) of the place kernel's summed memory grid, above which it works in bands of rows
GRID_ENTRIES = 1 << 20


@njit(cache=True)
def scene_words(past_slots, past_w, words_w, slot_n, counts, scene):
    """Word frequencies of the place memory: ``scene = sum_d w_d bincount(words of slot d)``.

    ``counts`` int64 (V,) scratch, zero on entry and on return; ``scene`` float64 (V,) is
    overwritten (the sum in the order of ``past_slots``, as numpy's would be).
    """
    V = scene.shape[0]
    scene[:] = 0.0
    for j in range(past_slots.shape[0]):
        s2 = past_slots[j]
        for i in range(slot_n[s2]):
            counts[words_w[s2, i]] += 1
        wd = past_w[j]
        for w in range(V):
            scene[w] += wd * counts[w]
            counts[w] = 0


@njit(cache=True, error_model="numpy")
def place_novelty(slot, past_slots, past_w, past_off, ring_weight, words_w, cell_start, excluded, hist, nwk, nk, alpha, beta,
                  beta_v, prior_words, word_prior, scene_words, scene_prior, n_rows, n_cols, word_count, out_pred,
                  out_surprise, out_past, out_z, grid_entries=GRID_ENTRIES):
    """Predictive perplexity and Bayesian surprise of every cell of ``slot``.

    Parameters
    ----------
    slot : int
        Slot of the described frame.
    past_slots : int64 (D,)
        Slots of the earlier frames used as the place memory.
    past_w : float64 (D,)
        Their weights.
    past_off : int64 (D, 2)
        (dx, dy) cell offsets: the place at cell (y, x) now is at (y + dy, x + dx) in that slot.
    ring_weight : float
        Weight of the 8 cells around the place.
    words_w : int32 (S, cap)
        Word ids, grouped by cell per slot (``cell_start``).
    excluded : uint8 (S, R*C)
        Cells left out of every place memory (non-zero: a focus the interpreter found there).
    hist : float32 (S*R*C + 1, Kp)
        Topic counts per cell.
    nwk : int32 (V, Kp); nk : float64 (K,)
        Topic-word counts and topic totals.
    alpha, beta, beta_v, prior_words, word_prior : float
        Priors, beta * V, the pseudo-count of the global mixture and the weight lambda of the
        topic mixture against the place's word counts.
    scene_words : float64 (V,)
        Word frequencies g_w of the memory (summing to 1, or all 0 without a memory).
    scene_prior : float
        Their weight kappa, in words.
    word_count : float64 (V,), zero on entry and on return
        Scratch for the place's word counts.
    out_pred, out_surprise, out_past, out_z : float64 (R*C,)
        Filled per cell; NaN for cells without words. ``out_past`` is the past word mass,
        ``out_z`` the ``predictive_z`` score.
    grid_entries : int
        Largest number of float64 entries of the summed memory grid (rows of cells are done in
        bands below it; :data:`GRID_ENTRIES` by default).
    """
    K = nk.shape[0]
    V = nwk.shape[0]
    q_place = np.empty(V)
    topic_term = np.empty(V)
    log_q = np.empty(V)
    n_cells = cell_start.shape[1] - 1
    total = 0.0
    for k in range(K):
        total += nk[k]
    pg = np.empty(K)
    inv_d = np.empty(K)
    for k in range(K):
        pg[k] = (nk[k] + alpha) / (total + K * alpha)
        inv_d[k] = 1.0 / (nk[k] + beta_v)
    # phi_kw once for all cells, topic-major so that the sum over topics vectorises over words
    phi = np.empty((K, V))
    for w in range(V):
        for k in range(K):
            phi[k, w] = (nwk[w, k] + beta) * inv_d[k]
    past = np.empty(K)
    theta = np.empty(K)
    own = np.empty(K)
    # The place memory of every cell at once: each earlier slot's cells, moved by the slot's
    # offset, are summed (weighted) into one grid that extends the frame's by a ring of cells
    # (the places just outside the view), topic counts and word counts apart; a cell's past is
    # then its own place of that grid plus ring_weight times the eight around it. The same sums
    # as visiting the 3x3 places of every slot per cell, in another order: each earlier cell is
    # read once instead of nine times. Bands of rows bound the grid's memory (about 8 MB) on
    # large frames and vocabularies.
    ce = n_cols + 2
    band = max(1, grid_entries // (ce * max(V, K)) - 2)
    D = past_slots.shape[0]
    # the word counts too, when the places hold enough words that summing a few dense rows per
    # cell costs less than adding each word of the 3x3 places of every slot (as on large frames,
    # whose cells hold few words each, it does not)
    n_past_words = 0
    for j in range(D):
        n_past_words += cell_start[past_slots[j], n_cells] - cell_start[past_slots[j], 0]
    dense_words = 8 * n_past_words >= n_cells * V
    acc_t = np.empty(((min(band, n_rows) + 2) * ce, K))
    acc_w = np.empty(((min(band, n_rows) + 2) * ce, V if dense_words else 1))
    for r0 in range(0, n_rows, band):
        r1 = min(n_rows, r0 + band)
        acc_t[:] = 0.0
        acc_w[:] = 0.0
        for j in range(D):
            s2 = past_slots[j]
            wd = past_w[j]
            if wd == 0.0:
                continue
            ox = past_off[j, 0]
            oy = past_off[j, 1]
            for yy in range(max(0, oy + r0 - 1), min(n_rows, oy + r1 + 1)):
                base = (yy - oy - r0 + 1) * ce - ox + 1
                for xx in range(max(0, ox - 1), min(n_cols, ox + n_cols + 1)):
                    c2 = yy * n_cols + xx
                    if excluded[s2, c2] != 0:
                        continue
                    e = base + xx
                    row = s2 * n_cells + c2
                    for k in range(K):
                        acc_t[e, k] += wd * hist[row, k]
                    if dense_words:
                        for i2 in range(cell_start[s2, c2], cell_start[s2, c2 + 1]):
                            acc_w[e, words_w[s2, i2]] += wd
        for c in range(r0 * n_cols, r1 * n_cols):
            start = cell_start[slot, c]
            end = cell_start[slot, c + 1]
            if end <= start:
                out_pred[c] = np.nan
                out_surprise[c] = np.nan
                out_past[c] = np.nan
                out_z[c] = np.nan
                continue
            y = c // n_cols
            x = c - y * n_cols
            # the cell's place in the summed grid and the eight around it (above, beside, below)
            e0 = (y - r0 + 1) * ce + x + 1
            up_l, up, up_r = e0 - ce - 1, e0 - ce, e0 - ce + 1
            left, right = e0 - 1, e0 + 1
            dn_l, dn, dn_r = e0 + ce - 1, e0 + ce, e0 + ce + 1
            for k in range(K):
                ring = (acc_t[up_l, k] + acc_t[up, k] + acc_t[up_r, k] + acc_t[left, k] + acc_t[right, k]
                        + acc_t[dn_l, k] + acc_t[dn, k] + acc_t[dn_r, k])
                past[k] = acc_t[e0, k] + ring_weight * ring
            if dense_words:
                for w in range(V):
                    ring = (acc_w[up_l, w] + acc_w[up, w] + acc_w[up_r, w] + acc_w[left, w] + acc_w[right, w]
                            + acc_w[dn_l, w] + acc_w[dn, w] + acc_w[dn_r, w])
                    word_count[w] = acc_w[e0, w] + ring_weight * ring
            else:
                for j in range(D):
                    s2 = past_slots[j]
                    wd = past_w[j]
                    for dy in range(-1, 2):
                        yy = y + past_off[j, 1] + dy
                        if yy < 0 or yy >= n_rows:
                            continue
                        for dx in range(-1, 2):
                            xx = x + past_off[j, 0] + dx
                            g = wd if (dx == 0 and dy == 0) else wd * ring_weight
                            if xx < 0 or xx >= n_cols or g == 0.0:
                                continue
                            c2 = yy * n_cols + xx
                            if excluded[s2, c2] != 0:
                                continue
                            for i2 in range(cell_start[s2, c2], cell_start[s2, c2 + 1]):
                                word_count[words_w[s2, i2]] += g
            mass = 0.0
            for k in range(K):
                mass += past[k]
            out_past[c] = mass
            denom = mass + prior_words
            for k in range(K):
                theta[k] = (past[k] + prior_words * pg[k]) / denom
            # p(w | place) over the whole vocabulary, once: its entropy and second moment (the null
            # distribution of the mean code length, the cell's words drawn from it), then the words' code length
            norm = 1.0 / (mass + scene_prior + word_prior)
            topic_term[:] = 0.0
            for k in range(K):
                tk = theta[k]
                for w in range(V):
                    topic_term[w] += phi[k, w] * tk
            for w in range(V):
                q = (word_count[w] + scene_prior * scene_words[w] + word_prior * topic_term[w]) * norm
                q_place[w] = q
                log_q[w] = log_fast(q)
                word_count[w] = 0.0
            # q = 0 (no word prior) adds 0 * finite: as if skipped. Two sums each: a shorter chain of adds.
            h0 = 0.0
            h1 = 0.0
            s0 = 0.0
            s1 = 0.0
            for w in range(0, V - 1, 2):
                a0 = q_place[w] * log_q[w]
                a1 = q_place[w + 1] * log_q[w + 1]
                h0 -= a0
                h1 -= a1
                s0 += a0 * log_q[w]
                s1 += a1 * log_q[w + 1]
            if V % 2 == 1:
                a0 = q_place[V - 1] * log_q[V - 1]
                h0 -= a0
                s0 += a0 * log_q[V - 1]
            h = h0 + h1
            m2 = s0 + s1
            ll = 0.0
            for i in range(start, end):
                ll += math.log(q_place[words_w[slot, i]])
            n = end - start
            var = max(m2 - h * h, 1e-6)
            out_z[c] = (-ll / n - h) * math.sqrt(n / var)
            out_pred[c] = math.exp(-ll / n)
            row = slot * n_cells + c
            so = 0.0
            for k in range(K):
                own[k] = hist[row, k] + alpha
                so += own[k]
            kl = 0.0
            for k in range(K):
                q = own[k] / so
                # theta_k > 0 always (prior_words > 0 or the past holds counts where own does)
                kl += q * math.log(q / max(theta[k], 1e-300))
            out_surprise[c] = kl
