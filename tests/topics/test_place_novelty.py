"""Place-novelty kinds of the topic model: a numpy oracle, planted scenes, registration."""

from __future__ import annotations

import numpy as np
import pytest

from hybridfocus.topics import SpatioTemporalTopicModel
from hybridfocus.types import WordObservations

W, H, CS = 256, 192, 32


def words_of(rng, t, place_words, shift_px=(0.0, 0.0), n_bg=400, V=120):
    """Background words (0-19 left of world x = 128, 20-39 right of it) plus clusters
    ``{(world_x, world_y): word id or ids}``."""
    xy = rng.uniform([0, 0], [W, H], size=(n_bg, 2))
    ids = rng.integers(0, 20, n_bg) + 20 * (xy[:, 0] + shift_px[0] >= 128)
    for (wx, wy), wid in place_words.items():
        p = np.array([wx, wy], float) - np.asarray(shift_px, float)
        pts = np.clip(p + rng.uniform(-6, 6, (12, 2)), 0, [W - 1, H - 1])
        ids_c = np.full(12, wid) if np.isscalar(wid) else rng.choice(wid, 12)
        if 0 <= p[0] < W and 0 <= p[1] < H:
            xy, ids = np.vstack([xy, pts]), np.concatenate([ids, ids_c])
    return WordObservations(ids.astype(np.int32), xy.astype(np.float32), t * 100_000_000, V, (W, H))


def cell_of(xy):
    return int(xy[1] // CS), int(xy[0] // CS)


def reference_predictive(m, frame=-1):
    """Slow numpy version of the kernel's predictive, surprise and predictive_z kinds."""
    s = m._slot_of_frame(frame)
    past, w, off = m._place_memory(s)
    rows, cols = m.grid_shape_
    nc = rows * cols
    K, V = m.n_topics, m.vocabulary_size
    nk = m.nk_
    pg = (nk + m.alpha) / (nk.sum() + K * m.alpha)
    phi = (m.nwk_.astype(float) + m.beta) / (nk + m.beta * V)  # (V, K)
    scene = np.zeros(V)
    for sl, wd in zip(past, w):
        scene += wd * np.bincount(m._words_w[sl, : m._slot_n[sl]], minlength=V)
    if scene.sum():
        scene /= scene.sum()
    pred, surp, zs = np.full(nc, np.nan), np.full(nc, np.nan), np.full(nc, np.nan)
    for c in range(nc):
        a, b = m._cell_start[s, c], m._cell_start[s, c + 1]
        if b <= a:
            continue
        y, x = divmod(c, cols)
        topics, counts = np.zeros(K), np.zeros(V)
        for sl, wd, (ox, oy) in zip(past, w, off):
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    yy, xx = y + oy + dy, x + ox + dx
                    if 0 <= yy < rows and 0 <= xx < cols and not m._slot_excluded[sl, yy * cols + xx]:
                        g = wd * (1.0 if dx == dy == 0 else m.place_ring_weight)
                        c2 = yy * cols + xx
                        topics += g * m._hist[sl * nc + c2, :K]
                        ws = m._words_w[sl, m._cell_start[sl, c2] : m._cell_start[sl, c2 + 1]]
                        np.add.at(counts, ws, g)
        mass = topics.sum()
        theta = (topics + m.place_prior_words * pg) / (mass + m.place_prior_words)
        ws = m._words_w[s, a:b]
        q_all = (counts + m.place_scene_prior * scene + m.place_word_prior * (phi @ theta)) / (
            mass + m.place_scene_prior + m.place_word_prior)
        p = q_all[ws]
        pred[c] = np.exp(-np.log(p).mean())
        # the mean code length against its distribution when the words are drawn from q_all
        h = -np.sum(q_all * np.log(q_all))
        var = max(np.sum(q_all * np.log(q_all) ** 2) - h * h, 1e-6)
        zs[c] = (-np.log(p).mean() - h) * np.sqrt(len(ws) / var)
        own = m._hist[s * nc + c, :K] + m.alpha
        q = own / own.sum()
        surp[c] = float(np.sum(q * np.log(q / theta)))
    return pred.reshape(rows, cols), surp.reshape(rows, cols), zs.reshape(rows, cols)


@pytest.mark.parametrize("weighting,lag,excluded,step_px,ring,n_bg", [
    ("age", 1, False, (5.0, 2.0), 0.5, 400), ("uniform", 3, False, (5.0, 2.0), 0.5, 400),
    ("age", 2, True, (5.0, 2.0), 0.5, 400),
    # places that left the view by more than a cell, in both directions; no ring
    ("uniform", 1, True, (-37.0, 29.0), 0.5, 400), ("age", 1, False, (41.0, -23.0), 0.0, 400),
    # few words a cell: the kernel adds the places' words one by one instead of summing dense rows
    ("age", 1, True, (-37.0, 29.0), 0.5, 30), ("uniform", 2, False, (5.0, 2.0), 0.0, 30)])
def test_kernel_matches_numpy_reference(weighting, lag, excluded, step_px, ring, n_bg):
    rng = np.random.default_rng(3)
    m = SpatioTemporalTopicModel(120, n_topics=5, cell_size_px=CS, refine_window=8, memory_weighting=weighting,
                                 memory_lag=lag, random_state=1, place_ring_weight=ring)
    for t in range(10):
        sh = (step_px[0] * t, step_px[1] * t)
        m.partial_fit(words_of(rng, t, {(100, 90): 100}, shift_px=sh, n_bg=n_bg), origin_px=sh)
        m.refine(n_sweeps=1)
        if excluded:  # a few cells of each frame left out of later memories
            m.exclude_cells(rng.random(m.grid_shape_) < 0.3)
    if excluded:
        assert m._slot_excluded.any()
    pred, surp, zs = reference_predictive(m)
    np.testing.assert_allclose(m.perplexity_map(-1, "predictive").values, pred, rtol=2e-5)
    np.testing.assert_allclose(m.perplexity_map(-1, "predictive_z").values, zs, rtol=2e-4, atol=1e-4)
    np.testing.assert_allclose(m.perplexity_map(-1, "surprise").values, surp, rtol=2e-4, atol=1e-6)
    assert np.isfinite(pred).sum() > (0.8 if n_bg > 100 else 0.3) * pred.size


@pytest.mark.parametrize("entries", [1, 6000])
def test_kernel_in_bands_of_rows_matches_numpy_reference(monkeypatch, entries):
    """A small grid budget splits the frame into bands of rows (one row; three): the same scores."""
    from hybridfocus.topics import _novelty

    rng = np.random.default_rng(5)
    m = SpatioTemporalTopicModel(120, n_topics=5, cell_size_px=CS, refine_window=8, memory_lag=1, random_state=2)
    for t in range(9):
        sh = (-21.0 * t, 13.0 * t)
        m.partial_fit(words_of(rng, t, {(100, 90): 100}, shift_px=sh), origin_px=sh)
        m.refine(n_sweeps=1)
        m.exclude_cells(rng.random(m.grid_shape_) < 0.2)
    pred, surp, zs = reference_predictive(m)
    whole = m.perplexity_map(-1, "predictive_z").values
    monkeypatch.setattr(_novelty, "GRID_ENTRIES", entries)
    np.testing.assert_allclose(m.perplexity_map(-1, "predictive").values, pred, rtol=2e-5)
    np.testing.assert_allclose(m.perplexity_map(-1, "predictive_z").values, zs, rtol=2e-4, atol=1e-4)
    np.testing.assert_allclose(m.perplexity_map(-1, "surprise").values, surp, rtol=2e-4, atol=1e-6)
    # bands only change which cells are summed together, not the order of the sums
    np.testing.assert_array_equal(m.perplexity_map(-1, "predictive_z").values, whole)


def run_stream(origins, n=24, lag=1, transient=None, registered=True, shift=(0.0, 0.0)):
    rng = np.random.default_rng(0)
    m = SpatioTemporalTopicModel(120, n_topics=4, cell_size_px=CS, refine_window=20, memory_lag=lag, random_state=0)
    for t in range(n):
        sh = (shift[0] * t, shift[1] * t)
        places = {(150, 100): 100}  # a static rare thing: there in every frame
        if transient is not None and t >= transient:
            places[(200, 140)] = np.arange(0, 8)  # common-looking words (the left background's), new at this place
        m.partial_fit(words_of(rng, t, places, shift_px=sh), origin_px=sh if registered else None)
        m.refine(n_sweeps=2)
    return m


def test_transient_common_looking_beats_static_rare():
    m = run_stream(None, transient=23)
    pred = m.perplexity_map(-1, "predictive").values
    static, transient = cell_of((150, 100)), cell_of((200, 140))
    # new in time at a place wins ...
    assert pred[transient] > pred[static]
    assert pred[transient] >= np.nanpercentile(pred, 95)
    # ... and the rare thing that is always there is not
    assert pred[static] <= np.nanmedian(pred) * 1.5


def test_predictive_z_is_calibrated_on_familiar_places_and_high_on_a_new_arrival():
    m = run_stream(None, transient=23)
    z = m.perplexity_map(-1, "predictive_z").values
    static, transient = cell_of((150, 100)), cell_of((200, 140))
    assert z[transient] == np.nanmax(z) and z[transient] > 5
    # familiar places: centred near 0 with a spread of about 1 (the words are drawn from what the place showed)
    others = np.isfinite(z)
    others[transient] = False
    rest = z[others]
    assert abs(np.median(rest)) < 1.5 and 0.3 < np.std(rest) < 3.0
    assert z[static] < 3


def test_alignment_decides_on_a_moving_camera():
    shift = (6.0, 2.0)
    aligned = run_stream(None, registered=True, shift=shift)
    unaligned = run_stream(None, registered=False, shift=shift)
    t = 23
    static = cell_of(np.array([150, 100]) - np.array(shift) * t)
    pa = aligned.perplexity_map(-1, "predictive").values
    pu = unaligned.perplexity_map(-1, "predictive").values
    # registered, the static thing is familiar at its place; unregistered it looks new
    assert pa[static] < np.nanmedian(pa) * 1.5
    assert pu[static] > 2 * pa[static]


def test_memory_lag_keeps_a_recent_arrival_new():
    short = run_stream(None, transient=14, lag=1)
    long_lag = run_stream(None, transient=14, lag=12)
    c = cell_of((200, 140))
    ps, pl = (m.perplexity_map(-1, "predictive").values for m in (short, long_lag))
    # 10 frames after it arrived: with lag 1 the place has learnt it, with lag 12 it has not
    assert pl[c] / np.nanmedian(pl) > 1.3 * ps[c] / np.nanmedian(ps)
    assert pl[c] >= np.nanmax(pl)


def test_origins_survive_save_and_load(tmp_path):
    m = run_stream(None, shift=(4.0, 0.0))
    path = tmp_path / "m.npz"
    m.save(path)
    back = SpatioTemporalTopicModel.load(path)
    np.testing.assert_array_equal(back._slot_origin_px, m._slot_origin_px)
    np.testing.assert_array_equal(back.perplexity_map(-1, "predictive").values, m.perplexity_map(-1, "predictive").values)


def test_bad_origin_and_parameters():
    m = SpatioTemporalTopicModel(120, n_topics=4, cell_size_px=CS)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="origin_px must be two finite numbers"):
        m.partial_fit(words_of(rng, 0, {}), origin_px=(np.nan, 0))
    for kw, msg in ((dict(memory_weighting="newest"), "memory_weighting"), (dict(memory_lag=0), "memory_lag"),
                    (dict(place_word_prior=0.0), "place_word_prior"), (dict(place_scene_prior=-1.0), "place_scene_prior")):
        with pytest.raises(ValueError, match=msg):
            SpatioTemporalTopicModel(120, **kw).partial_fit(words_of(rng, 0, {}))


def test_an_arrival_left_out_of_the_memory_stays_new_past_the_memory_lag():
    """What the interpreter flags is left out of later memories (the pipeline's ``memory_exclude``):
    the arrival keeps being compared with the place before it came, not with itself."""
    def z_at_end(exclude):
        rng = np.random.default_rng(0)
        m = SpatioTemporalTopicModel(120, n_topics=4, cell_size_px=CS, refine_window=20, memory_lag=3, random_state=0)
        arrival = cell_of((200, 140))
        for t in range(16):
            places = {(150, 100): 100}
            if t >= 5:
                places[(200, 140)] = np.arange(0, 8)
            m.partial_fit(words_of(rng, t, places))
            m.refine(n_sweeps=2)
            if exclude and t >= 5:
                mask = np.zeros(m.grid_shape_, bool)
                mask[arrival] = True
                m.exclude_cells(mask)
        return m.perplexity_map(-1, "predictive_z").values[arrival]

    remembered, left_out = z_at_end(False), z_at_end(True)
    assert remembered < 3  # 11 frames after it came, more than the lag: it is its own memory now
    assert left_out > 5 and left_out > remembered + 3


def test_left_out_cells_survive_save_and_load(tmp_path):
    rng = np.random.default_rng(1)
    m = SpatioTemporalTopicModel(120, n_topics=4, cell_size_px=CS, refine_window=6, random_state=0)
    for t in range(4):
        m.partial_fit(words_of(rng, t, {}))
    mask = np.zeros(m.grid_shape_, bool)
    mask[1, 2] = True
    m.exclude_cells(mask, frame=-2)
    m.save(tmp_path / "m.npz")
    m2 = SpatioTemporalTopicModel.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(m2._slot_excluded, m._slot_excluded)
    with pytest.raises(ValueError, match="mask must have"):
        m.exclude_cells(np.zeros((2, 2), bool))
