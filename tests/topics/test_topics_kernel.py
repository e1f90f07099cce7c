"""The Gibbs kernel against a slow numpy reference of the conditional, and state invariants."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from hybridfocus.topics import SpatioTemporalTopicModel
from hybridfocus.topics import _gibbs
from hybridfocus.topics.model import neighbourhood_offsets
from hybridfocus.types import WordObservations


def obs(ids, xy, t=0, V=6, wh=(64, 64)):
    return WordObservations(np.asarray(ids), np.asarray(xy, dtype=np.float32).reshape(-1, 2), t, V, wh)


def relayout(model: SpatioTemporalTopicModel, layout: str) -> SpatioTemporalTopicModel:
    """Re-pad the model's topic columns so that its refinement runs the chosen kernel: ``blocks``
    the general kernel (whole blocks of 8 topics, never 32 columns), ``lanes32`` the 32-lane one
    (any K <= 32: the lanes past K stay empty). In place; returns the model."""
    K = model.n_topics
    width = {"blocks": -(-K // 8) * 8, "lanes32": 32}[layout]
    if width == 32 and layout == "blocks":
        width = 40
    for name in ("_nwk", "_hist"):
        old = getattr(model, name)
        new = np.zeros((old.shape[0], width), dtype=old.dtype)
        new[:, :K] = old[:, :K]
        setattr(model, name, new)
    model._scratch = _gibbs.new_scratch(K, len(model._offsets), model._n_slots, width)
    return model


LAYOUTS = pytest.mark.parametrize("layout", ["blocks", "lanes32"])


def reference_conditional(model: SpatioTemporalTopicModel, slot: int, index: int) -> np.ndarray:
    """p(k) ∝ (n_kw + β)/(n_k + βV) · (n_ck + g·Σ_neigh n_c'k + α), the word removed, from scratch;
    with topic growth only the live topics, and the next unused one with weight αγ/V."""
    V, K = model.vocabulary_size, model.n_topics
    a, b, g = model.alpha, model.beta, model.g_sigma
    # recount everything from the labels (the window holds every frame in these tests)
    nwk = np.zeros((V, K))
    for s in model._window_slots():
        n = model._slot_n[s]
        np.add.at(nwk, (model._words_w[s, :n], model._words_z[s, :n]), 1)
    w = model._words_w[slot, index]
    z = model._words_z[slot, index]
    nwk[w, z] -= 1
    nk = nwk.sum(axis=0)
    rows, cols = model.grid_shape_
    cell = model._words_cell[slot, index]
    t = model._slot_time[slot]
    y, x = divmod(cell, cols)

    def counts(s, c):
        out = np.zeros(K)
        st_, en = model._cell_start[s, c], model._cell_start[s, c + 1]
        np.add.at(out, model._words_z[s, st_:en], 1)
        return out

    pool = counts(slot, cell)
    pool[z] -= 1
    for dt, dx, dy in neighbourhood_offsets(model.neighbourhood, model.neighbourhood_radius):
        tt, xx, yy = t + dt, x + dx, y + dy
        if not (0 <= xx < cols and 0 <= yy < rows and tt >= 0):
            continue
        s2 = tt % model._n_slots
        if model._slot_time[s2] != tt:
            continue
        pool += g * counts(s2, yy * cols + xx)
    p = (nwk[w] + b) / (nk + b * V) * (pool + a)
    ka = model.n_active_topics_
    p[ka:] = 0.0
    if model.gamma > 0 and ka < K:
        p[ka] = a * model.gamma / V
    return p / p.sum()


SCHEDULES = pytest.mark.parametrize("schedule", [_gibbs.refine_sweeps, _gibbs.refine_realtime],
                                    ids=["sweeps", "realtime"])
CONFIGS = pytest.mark.parametrize("neighbourhood,g_sigma,K,gamma", [
    ("cross", 0.5, 4, 0.0),
    ("box", 1.0, 4, 0.0),
    ("cross", 0.5, 20, 0.0),  # three blocks of topics, the last padded
    ("cross", 0.5, 24, 3.0),  # topic growth: live topics and the new-topic slot
    ("cross", 0.5, 32, 3.0),  # every lane of the 32-lane kernel, with growth
])


def model_with_newest_cell(neighbourhood, g_sigma, K, gamma, words, layout="blocks"):
    """A refined model whose newest frame holds only ``words``, all in cell (0, 1); and its slot."""
    rng = np.random.default_rng(3)
    V = 6
    model = SpatioTemporalTopicModel(V, K, alpha=0.3, beta=0.5, g_sigma=g_sigma, neighbourhood=neighbourhood,
                                     gamma=gamma, random_state=1)
    for t in range(3):
        n = 40
        model.partial_fit(obs(rng.integers(0, V, n), rng.uniform(0, 63.9, (n, 2)), t=t, V=V))
        if t == 0:
            relayout(model, layout)
    model.refine(n_sweeps=5)  # a non-trivial state
    model.partial_fit(obs(words, [[40.0 + i, 10.0] for i in range(len(words))], t=3, V=V))
    if gamma > 0:
        assert model.n_active_topics_ < K
    return model, int(model._window_slots()[-1])


def draw_newest_cell(model, slot, schedule, n_trials, n_words):
    """Labels of the newest cell's words after one visit, from ``n_trials`` seeds, int (n_trials, n_words)."""
    out = np.empty((n_trials, n_words), dtype=np.int64)
    for i in range(n_trials):
        trial = copy.deepcopy(model)
        trial._rng[0] = np.uint64(1 + 7919 * i)
        # the only cell, once: one sweep, or as many realtime resamples as it has words
        schedule(trial._gibbs_state(), np.array([slot]), 1 if schedule is _gibbs.refine_sweeps else n_words)
        out[i] = trial._words_z[slot, :n_words]
    return out


@LAYOUTS
@SCHEDULES
@CONFIGS
def test_sampled_topic_follows_reference_conditional(neighbourhood, g_sigma, K, gamma, schedule, layout):
    model, slot = model_with_newest_cell(neighbourhood, g_sigma, K, gamma, [2], layout)
    expected = reference_conditional(model, slot, 0)
    support = expected > 0
    assert expected.max() > 1.5 * expected[support].min()  # the test can tell a wrong conditional from uniform
    n_trials = 6000
    observed = np.bincount(draw_newest_cell(model, slot, schedule, n_trials, 1)[:, 0], minlength=K)
    assert not observed[~support].any()
    _, pvalue = stats.chisquare(observed[support], expected[support] * n_trials)
    assert pvalue > 1e-3, (observed / n_trials, expected)


@LAYOUTS
@SCHEDULES
@CONFIGS
def test_second_word_follows_reference_conditional_after_the_first(neighbourhood, g_sigma, K, gamma, schedule, layout):
    """Two words in one cell: the second word's conditional is computed before the first word's draw
    and patched after its move; the joint of both new labels must be the sequential Gibbs one."""
    model, slot = model_with_newest_cell(neighbourhood, g_sigma, K, gamma, [2, 2], layout)
    p1 = reference_conditional(model, slot, 0)
    joint = np.zeros((K, K))
    for k1 in np.flatnonzero(p1):
        after = copy.deepcopy(model)
        after._words_z[slot, 0] = k1
        after._active_k[0] = max(after._active_k[0], k1 + 1)
        joint[k1] = p1[k1] * reference_conditional(after, slot, 1)
    n_trials = 6000
    z = draw_newest_cell(model, slot, schedule, n_trials, 2)
    observed = np.bincount(z[:, 0] * K + z[:, 1], minlength=K * K).astype(float)
    expected = joint.ravel() * n_trials
    assert not observed[expected == 0].any()
    big = expected >= 5  # the rarer pairs pooled into one bin
    obs_bins = np.r_[observed[big], observed[~big].sum()]
    exp_bins = np.r_[expected[big], expected[~big].sum()]
    keep = exp_bins > 0
    _, pvalue = stats.chisquare(obs_bins[keep], exp_bins[keep])
    assert pvalue > 1e-3, (observed.reshape(K, K) / n_trials, joint)


def assert_consistent(model: SpatioTemporalTopicModel) -> None:
    """Counts and cell histograms agree with a recount from the labels; padding stays zero."""
    V, K = model.vocabulary_size, model.n_topics
    nwk = np.zeros((V, K), dtype=np.int64)
    for s in model._window_slots():
        n = model._slot_n[s]
        np.add.at(nwk, (model._words_w[s, :n], model._words_z[s, :n]), 1)
        cells = model._words_cell[s, :n]
        assert np.all(np.diff(cells) >= 0)
        np.testing.assert_array_equal(np.bincount(cells, minlength=model._cell_start.shape[1] - 1),
                                      np.diff(model._cell_start[s]))
        nc = model._cell_start.shape[1] - 1
        hist = np.zeros((nc, model._hist.shape[1]))
        np.add.at(hist, (cells, model._words_z[s, :n]), 1)
        np.testing.assert_array_equal(model._hist[s * nc : (s + 1) * nc], hist)
    assert not model._hist[-1].any()  # the zero row of missing neighbours
    np.testing.assert_array_equal(model.nwk_, nwk)
    assert not model._nwk[:, K:].any()
    np.testing.assert_array_equal(model.nk_, nwk.sum(axis=0))
    for s in model._window_slots():
        assert np.all(model._words_z[s, : model._slot_n[s]] < model.n_active_topics_)


@settings(max_examples=40, deadline=None)
@given(
    K=st.integers(1, 32),
    V=st.integers(1, 30),
    g_sigma=st.sampled_from([0.0, 0.3, 0.5, 1.0]),
    neighbourhood=st.sampled_from(["cross", "box"]),
    cell_time=st.integers(1, 3),
    gamma=st.sampled_from([0.0, 0.0, 5.0]),
    seed=st.integers(0, 10_000),
    n_frames=st.integers(1, 6),
    layout=st.sampled_from(["blocks", "lanes32"]),
)
def test_invariants_hold_after_refinement(K, V, g_sigma, neighbourhood, cell_time, gamma, seed, n_frames, layout):
    rng = np.random.default_rng(seed)
    model = SpatioTemporalTopicModel(V, K, alpha=0.2, beta=0.7, g_sigma=g_sigma, neighbourhood=neighbourhood,
                                     cell_time=cell_time, gamma=gamma, refine_window=n_frames * cell_time,
                                     random_state=seed)
    for t in range(n_frames):
        n = int(rng.integers(0, 30))
        model.partial_fit(obs(rng.integers(0, V, n), rng.uniform(0, [95.9, 69.9], (n, 2)), t=t, V=V, wh=(96, 70)))
        if t == 0:
            relayout(model, layout)
        model.refine(n_samples=int(rng.integers(0, 200)))
    model.refine(n_sweeps=2)
    assert_consistent(model)
    assert 1 <= model.n_active_topics_ <= K


@pytest.mark.parametrize("K", [8, 32])  # the general kernel and the 32-lane one
def test_fixed_seed_gives_identical_runs(K):
    def run():
        rng = np.random.default_rng(0)
        m = SpatioTemporalTopicModel(50, K, random_state=42)
        for t in range(5):
            m.partial_fit(obs(rng.integers(0, 50, 200), rng.uniform(0, 127, (200, 2)), t=t, V=50, wh=(128, 128)))
            m.refine(n_samples=3000)
        m.refine(n_sweeps=3)
        return m

    a, b = run(), run()
    np.testing.assert_array_equal(a._words_z, b._words_z)
    np.testing.assert_array_equal(a.nwk_, b.nwk_)
    c = SpatioTemporalTopicModel(50, K, random_state=43)
    rng = np.random.default_rng(0)
    for t in range(5):
        c.partial_fit(obs(rng.integers(0, 50, 200), rng.uniform(0, 127, (200, 2)), t=t, V=50, wh=(128, 128)))
        c.refine(n_samples=3000)
    assert not np.array_equal(a._words_z, c._words_z)


def lda_posterior(words_by_cell, V, K, alpha, beta):
    """Exact LDA posterior over all labelings (enumeration), as a dict state -> probability."""
    from itertools import product
    from math import lgamma

    flat = [(c, w) for c, ws in enumerate(words_by_cell) for w in ws]
    logp = {}
    for z in product(range(K), repeat=len(flat)):
        nkw = np.zeros((K, V))
        nck = np.zeros((len(words_by_cell), K))
        for (c, w), k in zip(flat, z):
            nkw[k, w] += 1
            nck[c, k] += 1
        lp = sum(lgamma(n + beta) for n in nkw.ravel()) - sum(lgamma(n + beta * V) for n in nkw.sum(1))
        lp += sum(lgamma(n + alpha) for n in nck.ravel()) - sum(lgamma(n + K * alpha) for n in nck.sum(1))
        logp[z] = lp
    top = max(logp.values())
    total = sum(np.exp(v - top) for v in logp.values())
    return {z: float(np.exp(v - top) / total) for z, v in logp.items()}


@LAYOUTS
@pytest.mark.parametrize("step", [{"n_sweeps": 1}, {"n_samples": 5}], ids=["sweeps", "realtime"])
def test_chain_samples_the_exact_lda_posterior_without_neighbours(step, layout):
    """With g_sigma = 0 the conditional is plain collapsed LDA, whose stationary distribution is
    known exactly: the chain over multi-word cells (deferred removals, the pipelined next-word
    conditional and its patches), by sweeps or by ROST's random cell picks, must visit labelings
    with those probabilities."""
    V, K, alpha, beta = 3, 2, 0.5, 0.3
    cells = [[0, 0, 1], [2, 1]]
    m = SpatioTemporalTopicModel(V, K, alpha=alpha, beta=beta, g_sigma=0.0, random_state=5)
    xy = [[5.0, 5.0]] * 3 + [[40.0, 5.0]] * 2
    m.partial_fit(obs([0, 0, 1, 2, 1], xy, V=V))
    relayout(m, layout)
    slot = int(m._window_slots()[0])
    exact = lda_posterior(cells, V, K, alpha, beta)
    counts: dict[tuple, int] = {}
    n_sweeps = 30_000
    for _ in range(n_sweeps):
        m.refine(**step)
        # words are stored grouped by cell in arrival order: cell 0's three, then cell 1's two
        state = tuple(int(v) for v in m._words_z[slot, :5])
        counts[state] = counts.get(state, 0) + 1
    states = sorted(exact)
    observed = np.array([counts.get(s, 0) for s in states], dtype=float) / n_sweeps
    expected = np.array([exact[s] for s in states])
    assert 0.5 * np.abs(observed - expected).sum() < 0.03, (observed, expected)
    assert_consistent(m)


def test_layouts_select_their_kernels():
    """The kernel is chosen by the topic columns: 32 (any K from 25 to 32 by default) the 32-lane one."""
    assert SpatioTemporalTopicModel(10, 32).partial_fit(obs([1], [[3.0, 3.0]], V=10))._nwk.shape[1] == 32
    assert SpatioTemporalTopicModel(10, 20).partial_fit(obs([1], [[3.0, 3.0]], V=10))._nwk.shape[1] == 24
    m = relayout(SpatioTemporalTopicModel(10, 32).partial_fit(obs([1], [[3.0, 3.0]], V=10)), "blocks")
    assert m._nwk.shape[1] == 40 and m._scratch[0].shape[0] == 40
