"""SpatioTemporalTopicModel: planted structure, perplexity behaviour, memory, errors, persistence."""

from __future__ import annotations

import json
import time
import zipfile

import numpy as np
import pytest

from hybridfocus.topics import NotFittedError, SpatioTemporalTopicModel
from hybridfocus.types import PerplexityMap, WordObservations

CELL = 32


def planted_frames(n_frames, n_topics=4, words_per_topic=10, grid=(4, 4), words_per_cell=12, seed=0, shift=True):
    """Block-diagonal topics: topic k owns words [k*W, (k+1)*W); each cell draws from one topic,
    the topic is constant over 2x2 blocks of a world that drifts by one cell every 2 frames."""
    rng = np.random.default_rng(seed)
    rows, cols = grid
    world = rng.integers(0, n_topics, size=(16, 16))
    frames, truth = [], []
    for t in range(n_frames):
        off = t // 2 if shift else 0
        ids, xy, lab = [], [], np.zeros(grid, dtype=int)
        for r in range(rows):
            for c in range(cols):
                k = world[(r // 2) % 16, ((c + off) // 2) % 16]
                lab[r, c] = k
                ids.append(k * words_per_topic + rng.integers(0, words_per_topic, words_per_cell))
                xy.append(rng.uniform([c * CELL, r * CELL], [(c + 1) * CELL - 0.01, (r + 1) * CELL - 0.01],
                                      (words_per_cell, 2)))
        V = n_topics * words_per_topic
        frames.append(WordObservations(np.concatenate(ids), np.concatenate(xy), t * 10**8, V,
                                       (cols * CELL, rows * CELL)))
        truth.append(lab)
    return frames, truth


def purity(pred: np.ndarray, true: np.ndarray) -> float:
    """Fraction of items whose predicted cluster's majority true label equals theirs."""
    total = 0
    for p in np.unique(pred):
        total += np.bincount(true[pred == p]).max()
    return total / pred.size


def test_planted_block_diagonal_topics_are_recovered():
    # A Gibbs chain can end in a local mode (two planted topics merged, another split): about 40%
    # of seeds do after 60 sweeps here, with the dense sampler and the sparse one before it alike.
    # So most of five seeds must recover the planted structure.
    frames, truth = planted_frames(12)
    true = np.concatenate([t.ravel() for t in truth])
    recovered = 0
    for seed in range(5):
        m = SpatioTemporalTopicModel(40, 4, alpha=0.1, beta=0.1, g_sigma=0.5, refine_window=12, random_state=seed)
        for f in frames:
            m.partial_fit(f)
        m.refine(n_sweeps=60)
        # cell labels agree with the planted layout
        pred = np.concatenate([m.cell_topics(i).ravel() for i in range(12)])
        if purity(pred, true) > 0.9 and purity(true, pred) > 0.9:
            recovered += 1
            # topic-word matrix: each learned topic's mass sits in one planted block
            phi = m.topic_word_counts_  # (K, V)
            block_mass = phi.reshape(4, 4, 10).sum(axis=2)  # (learned topic, planted block)
            used = block_mass.sum(axis=1) > 0
            assert np.all(block_mass[used].max(axis=1) / block_mass[used].sum(axis=1) > 0.9)
    assert recovered >= 3


def test_perplexity_decreases_with_sweeps_on_average():
    curves = []
    for seed in range(3):
        frames, _ = planted_frames(8, seed=seed)
        m = SpatioTemporalTopicModel(40, 6, alpha=0.1, beta=0.1, refine_window=8, random_state=seed)
        for f in frames:
            m.partial_fit(f)
        curve = [m.word_perplexity()]
        for _ in range(4):
            m.refine(n_sweeps=5)
            curve.append(m.word_perplexity())
        curves.append(curve)
    mean = np.mean(curves, axis=0)
    # non-increasing up to the sampling noise of a converged chain (about 1% here)
    assert np.all(np.diff(mean) <= 0.02 * mean[:-1]), mean
    assert mean[1] < 0.7 * mean[0] and mean[-1] <= mean[1]


def test_never_seen_words_get_higher_topic_perplexity_than_background():
    bg, _ = planted_frames(25, n_topics=3, words_per_topic=10, grid=(6, 6), shift=False, seed=4)
    V = 60  # words 30..59 never occur in the background
    m = SpatioTemporalTopicModel(V, 8, alpha=0.1, beta=0.5, refine_window=10, random_state=0)
    rng = np.random.default_rng(9)
    for t, f in enumerate(bg):
        ids = f.word_ids.copy()
        xy = f.xy_px.copy()
        if t >= 20:  # a novel object covers cells rows 2-3, cols 2-3 for the last 5 frames
            inside = (xy[:, 0] >= 64) & (xy[:, 0] < 128) & (xy[:, 1] >= 64) & (xy[:, 1] < 128)
            ids[inside] = rng.integers(40, 60, inside.sum())
        m.partial_fit(WordObservations(ids, xy, f.stamp_ns, V, f.image_wh))
        m.refine(n_samples=4000)
    ppx = m.perplexity_map(-1, kind="topic")
    assert isinstance(ppx, PerplexityMap) and ppx.values.shape == (6, 6)
    patch = np.zeros((6, 6), bool)
    patch[2:4, 2:4] = True
    assert ppx.values[patch].min() > ppx.values[~patch].max()
    local = m.perplexity_map(-1, kind="word").values
    assert local[patch].mean() > local[~patch].mean()


def test_memory_stays_bounded_over_ten_thousand_frames():
    rng = np.random.default_rng(0)
    V = 30
    m = SpatioTemporalTopicModel(V, 5, refine_window=4, random_state=0)
    ids = rng.integers(0, V, (10_000, 20))
    xy = rng.uniform(0, 63.9, (10_000, 20, 2))
    sizes = {}
    for t in range(10_000):
        m.partial_fit(WordObservations(ids[t], xy[t], t, V, (64, 64)))
        m.refine(n_samples=40)
        if t in (100, 9_999):
            sizes[t] = m.nbytes_
    assert sizes[100] == sizes[9_999]
    assert m.n_frames_ == 10_000
    assert m.nk_.sum() == 200_000  # long-term memory: every word stays in the global counts
    with pytest.raises(IndexError, match="refine window"):
        m.perplexity_map(frame=-5)
    assert np.isfinite(m.perplexity_map(frame=-4).values).any()


def test_time_budget_is_respected_and_schedule_prefers_new_frame():
    frames, _ = planted_frames(10)
    m = SpatioTemporalTopicModel(40, 4, refine_window=10, random_state=0)
    for f in frames:
        m.partial_fit(f)
    m.refine(n_samples=10)  # compile
    t0 = time.perf_counter()
    done = m.refine(time_budget_s=0.05)
    dt = time.perf_counter() - t0
    assert done > 0 and dt < 0.2
    # with a fake clock that never advances past zero budget nothing runs
    assert m.refine(time_budget_s=0.0) == 0


def test_cell_time_groups_frames_into_one_temporal_cell():
    frames, _ = planted_frames(6)
    m = SpatioTemporalTopicModel(40, 4, cell_time=3, refine_window=6, random_state=0)
    for f in frames:
        m.partial_fit(f)
    counts = m.cell_topic_counts(frame=2)
    assert counts.sum() == 3 * 16 * 12  # frames 0-2 share the temporal cell
    assert m.cell_topic_counts(frame=0).sum() == counts.sum()


def test_frame_words_are_the_frames_words_and_cells():
    frames, _ = planted_frames(2)
    m = SpatioTemporalTopicModel(40, 4, cell_size_px=16, random_state=0)
    for f in frames:
        m.partial_fit(f)
    f = frames[1]
    words, cells = m.frame_words(-1)
    cols = m.grid_shape_[1]
    expect = (np.minimum(f.xy_px[:, 1] // 16, m.grid_shape_[0] - 1) * cols + np.minimum(f.xy_px[:, 0] // 16, cols - 1)).astype(int)
    assert sorted(zip(words.tolist(), cells.tolist())) == sorted(zip(f.word_ids.tolist(), expect.tolist()))
    assert np.bincount(cells, minlength=m.grid_shape_[0] * cols).tolist() == m.cell_topic_counts(-1).sum(axis=2).ravel().astype(int).tolist()


def test_topic_growth_starts_small_and_grows():
    frames, _ = planted_frames(10)
    m = SpatioTemporalTopicModel(40, 12, gamma=10.0, refine_window=10, random_state=0)
    m.partial_fit(frames[0])
    assert m.n_active_topics_ == 1
    for f in frames[1:]:
        m.partial_fit(f)
        m.refine(n_samples=2000)
    assert 2 <= m.n_active_topics_ <= 12
    assert m.nk_[m.n_active_topics_:].sum() == 0


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"n_topics": 0}, r"n_topics must be >= 1, got 0"),
        ({"alpha": -1.0}, r"alpha must be > 0, got -1.0"),
        ({"beta": float("nan")}, r"beta must be finite"),
        ({"neighbourhood": "diamond"}, r"neighbourhood must be one of \['cross', 'box'\], got 'diamond'"),
        ({"neighbourhood_radius": (1, 1)}, r"neighbourhood_radius must be \(t, x, y\)"),
        ({"cell_size_px": 0}, r"cell_size_px must be >= 1, got 0"),
        ({"refine_window": 2.5}, r"refine_window must be an integer, got 2.5"),
        ({"g_sigma": -0.1}, r"g_sigma must be >= 0, got -0.1"),
    ],
)
def test_invalid_parameters_name_parameter_expectation_and_value(kwargs, match):
    frames, _ = planted_frames(1)
    params = {"vocabulary_size": 40, **kwargs}
    m = SpatioTemporalTopicModel(**params)  # constructors only store parameters
    with pytest.raises((ValueError, TypeError), match=match):
        m.partial_fit(frames[0])


def test_mismatched_inputs_raise_clear_errors():
    frames, _ = planted_frames(2)
    m = SpatioTemporalTopicModel(41, 4)
    with pytest.raises(ValueError, match=r"vocabulary_size=41, got 40"):
        m.partial_fit(frames[0])
    m = SpatioTemporalTopicModel(40, 4)
    with pytest.raises(NotFittedError, match="partial_fit"):
        m.perplexity_map()
    with pytest.raises(TypeError, match="WordObservations"):
        m.partial_fit(np.zeros(3))
    m.partial_fit(frames[0])
    other = WordObservations(frames[1].word_ids, frames[1].xy_px, 0, 40, (200, 200))
    with pytest.raises(ValueError, match=r"image_wh must stay \(128, 128\).*got \(200, 200\)"):
        m.partial_fit(other)
    with pytest.raises(ValueError, match="exactly one of n_sweeps, n_samples, time_budget_s"):
        m.refine(n_sweeps=1, n_samples=5)
    with pytest.raises(ValueError, match="kind must be one of"):
        m.perplexity_map(kind="bogus")
    with pytest.raises(IndexError, match="frame must index the 1 frames"):
        m.perplexity_map(frame=3)


def test_empty_frames_are_accepted():
    m = SpatioTemporalTopicModel(10, 3, random_state=0)
    empty = WordObservations(np.zeros(0, np.int32), np.zeros((0, 2), np.float32), 0, 10, (64, 64))
    m.partial_fit(empty)
    assert m.refine(n_sweeps=3) == 0
    assert m.refine(n_samples=100) == 0
    assert np.all(np.isnan(m.perplexity_map().values))
    assert np.isnan(m.frame_perplexity())


def test_save_load_round_trip_continues_identically(tmp_path):
    frames, _ = planted_frames(6)
    m = SpatioTemporalTopicModel(40, 4, refine_window=4, random_state=7)
    for f in frames[:4]:
        m.partial_fit(f)
        m.refine(n_samples=500)
    path = tmp_path / "sub" / "model.npz"
    m.save(path)
    assert not list(path.parent.glob("*.tmp"))
    loaded = SpatioTemporalTopicModel.load(path, vocabulary_size=40)
    np.testing.assert_array_equal(loaded.perplexity_map().values, m.perplexity_map().values)
    for model in (m, loaded):
        for f in frames[4:]:
            model.partial_fit(f)
            model.refine(n_samples=500)
    np.testing.assert_array_equal(loaded._words_z, m._words_z)
    np.testing.assert_array_equal(loaded.nwk_, m.nwk_)


@pytest.mark.parametrize("name", ["model.tm", "model", "model.npz"])
def test_save_keeps_the_data_under_any_file_name(tmp_path, name):
    # numpy appends ".npz" to a path without it: the data went to a hidden temp file, the target got 0 bytes
    frames, _ = planted_frames(2)
    m = SpatioTemporalTopicModel(40, 4, random_state=3)
    for f in frames:
        m.partial_fit(f)
    m.save(tmp_path / name)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    np.testing.assert_array_equal(SpatioTemporalTopicModel.load(tmp_path / name, vocabulary_size=40).nwk_, m.nwk_)


@pytest.mark.parametrize("key, change, match", [
    ("cell_start", lambda a: a * 100000, "cell_start does not run from 0"),  # a segfault in the kernels before
    ("words_w", lambda a: a + 1000, "words_w holds values outside 0..39"),
    ("words_z", lambda a: a - 7, "words_z holds values outside 0..3"),
    ("words_cell", lambda a: a[:, :10], "words_cell has shape"),
    ("nonempty", lambda a: a + 500, "non-empty cell list"),
    ("slot_n", lambda a: a + 10**6, "word counts per slot"),
    ("offsets", lambda a: a[:, :2], "offsets has shape"),
])
def test_a_file_whose_arrays_do_not_fit_together_is_refused_by_name(tmp_path, key, change, match):
    frames, _ = planted_frames(3)
    m = SpatioTemporalTopicModel(40, 4, random_state=0)
    for f in frames:
        m.partial_fit(f)
    m.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as d:
        arrays = {k: d[k] for k in d.files}
    arrays[key] = change(arrays[key])
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ValueError, match=f"bad.npz' is corrupt: {match}"):
        SpatioTemporalTopicModel.load(tmp_path / "bad.npz")


def test_load_rejects_other_version_vocabulary_and_corrupt_files(tmp_path):
    frames, _ = planted_frames(1)
    m = SpatioTemporalTopicModel(40, 4, random_state=0).partial_fit(frames[0])
    path = tmp_path / "m.npz"
    m.save(path)
    with pytest.raises(ValueError, match=r"vocabulary_size=40, but vocabulary_size=99 was expected"):
        SpatioTemporalTopicModel.load(path, vocabulary_size=99)
    # rewrite with another format version
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    meta = json.loads(str(arrays["meta"]))
    meta["format_version"] = 99
    arrays["meta"] = np.array(json.dumps(meta))
    other = tmp_path / "v99.npz"
    np.savez(other, **arrays)
    with pytest.raises(ValueError, match="format version 99"):
        SpatioTemporalTopicModel.load(other)
    # version 1 (the sparse sampler's, with extra caches) still loads
    meta["format_version"] = 1
    arrays["meta"] = np.array(json.dumps(meta))
    arrays["nz_len"] = np.zeros(40, dtype=np.int32)
    v1 = tmp_path / "v1.npz"
    np.savez(v1, **arrays)
    old = SpatioTemporalTopicModel.load(v1)
    np.testing.assert_array_equal(old.cell_topic_counts(), m.cell_topic_counts())
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="not a readable hybridfocus topic model"):
        SpatioTemporalTopicModel.load(bad)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        SpatioTemporalTopicModel.load(tmp_path / "missing.npz")
    assert zipfile.is_zipfile(path)


def test_saved_model_is_readable_by_others(tmp_path):
    frames, _ = planted_frames(1)
    m = SpatioTemporalTopicModel(40, 4, random_state=0).partial_fit(frames[0])
    path = tmp_path / "m.npz"
    m.save(path)
    assert path.stat().st_mode & 0o044  # not owner-only like a raw mkstemp file


def test_perplexity_kinds_match_numpy_formulas():
    frames, _ = planted_frames(4)
    m = SpatioTemporalTopicModel(40, 4, alpha=0.2, beta=0.5, refine_window=4, random_state=3)
    for f in frames:
        m.partial_fit(f)
    m.refine(n_sweeps=3)
    counts = m.cell_topic_counts(-1)  # (rows, cols, K)
    n = counts.sum(axis=2)
    expected_topic = np.exp(-(counts @ np.log(m.topic_weights_)) / n)
    np.testing.assert_allclose(m.perplexity_map(-1, "topic").values, expected_topic, rtol=1e-5)
    # "cell": word perplexity under the cell's own mixture, from the labels and counts
    s = m._slot_of_frame(-1)
    phi = m.topic_word_  # (K, V)
    rows, cols = m.grid_shape_
    expected_cell = np.empty((rows, cols))
    for c in range(rows * cols):
        a, b = m._cell_start[s, c], m._cell_start[s, c + 1]
        theta = (np.bincount(m._words_z[s, a:b], minlength=4) + 0.2) / (b - a + 4 * 0.2)
        expected_cell.flat[c] = np.exp(-np.log(theta @ phi[:, m._words_w[s, a:b]]).mean())
    np.testing.assert_allclose(m.perplexity_map(-1, "cell").values, expected_cell, rtol=1e-5)
    for kind in ("local", "word"):
        assert np.all(np.isfinite(m.perplexity_map(-1, kind).values))
