"""NoveltyInterpreter: calibrated against the past, gated, groups for the hybrid focus."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus.focus import NoveltyInterpreter, score_of_map
from hybridfocus.types import PerplexityMap

SEC = 1_000_000_000


def pmap(values, t, kind="predictive"):
    return PerplexityMap(np.asarray(values, np.float32), 32, int(t * SEC / 10), kind)


def control_maps(n, seed=0, shape=(8, 10)):
    rng = np.random.default_rng(seed)
    return [pmap(np.exp(rng.normal(3.0, 0.2, shape)), t) for t in range(n)]


def test_control_stream_gives_no_focus():
    it = NoveltyInterpreter(warmup_s=1.0)
    res = [it.interpret(m) for m in control_maps(200)]
    assert all(r.warming_up for r in res[:10])
    after = res[10:]
    assert sum(r.focus.has_focus for r in after) <= 0.01 * len(after)
    assert all(math.isfinite(r.novelty) and r.novelty < 6 for r in after)


def test_a_new_region_is_focused_with_its_novelty():
    it = NoveltyInterpreter(warmup_s=1.0)
    maps = control_maps(40)
    for m in maps[:30]:
        it.interpret(m)
    v = maps[30].values.copy()
    v[2:4, 5:7] = np.exp(5.0)  # 10 sigmas above
    r = it.interpret(pmap(v, 30))
    assert r.focus.has_focus and r.focus.source == "bottom_up"
    assert r.novelty > 8 and r.focus.score == pytest.approx(r.novelty)
    assert {tuple(c) for c in r.groups[0].cells} == {(2, 5), (2, 6), (3, 5), (3, 6)}
    np.testing.assert_allclose(r.focus.xy_px, [6 * 32, 3 * 32])
    # the new cells did not move the statistics: the next control frame stays quiet
    assert not it.interpret(maps[31]).focus.has_focus


def test_a_deferred_focus_is_left_to_focus_of_with_the_same_statistics():
    """``defer_focus``: above the gate no groups and no focus, the same novelty, z and later
    statistics; ``focus_of`` on its z gives what the interpreter would have."""
    maps = control_maps(40)
    v = maps[30].values.copy()
    v[2:4, 5:7] = np.exp(5.0)
    maps[30] = pmap(v, 30)
    plain, deferred = NoveltyInterpreter(warmup_s=1.0), NoveltyInterpreter(warmup_s=1.0, defer_focus=True)
    for m in maps:
        a, b = plain.interpret(m), deferred.interpret(m)
        assert not b.focus.has_focus and b.groups == []
        assert (a.novelty == b.novelty) or (math.isnan(a.novelty) and math.isnan(b.novelty))
        np.testing.assert_array_equal(a.volume, b.volume)
        if a.focus.has_focus:
            groups, focus = deferred.focus_of(b.volume, b.accepted, b.novelty, 32, m.stamp_ns)
            np.testing.assert_array_equal(focus.xy_px, a.focus.xy_px)
            assert [g.cells.tolist() for g in groups] == [g.cells.tolist() for g in a.groups]
    assert plain.mean_ == deferred.mean_ and plain.sigma_ == deferred.sigma_


def test_gate_threshold_decides():
    maps = control_maps(31)
    v = maps[30].values.copy()
    v[4, 4] = np.exp(3.0 + 0.2 * 6)  # about 6 sigmas
    for gate, expect in ((4.0, True), (12.0, False)):
        it = NoveltyInterpreter(gate_z=gate, warmup_s=1.0)
        for m in maps[:30]:
            it.interpret(m)
        r = it.interpret(pmap(v, 30))
        assert r.focus.has_focus is expect
        assert (len(r.groups) > 0) is expect  # a gated frame offers the hybrid focus nothing
        assert r.novelty > 4


def test_surprise_maps_are_used_as_they_are():
    m = PerplexityMap(np.array([[0.5, np.nan]], np.float32), 32, 0, "surprise")
    s = score_of_map(m)
    assert s[0, 0] == pytest.approx(0.5) and np.isnan(s[0, 1])
    assert score_of_map(pmap([[math.e]], 0))[0, 0] == pytest.approx(1.0)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.05, 3.0), st.floats(-5, 5), st.integers(0, 10_000))
def test_novelty_is_invariant_to_scale_of_the_perplexity(sd, shift, seed):
    """z-scores of log-perplexities do not change when every perplexity is multiplied by e^shift."""
    rng = np.random.default_rng(seed)
    base = rng.normal(3.0, sd, (30, 4, 5))
    a, b = NoveltyInterpreter(warmup_s=0.5), NoveltyInterpreter(warmup_s=0.5)
    for t, v in enumerate(base):
        ra = a.interpret(pmap(np.exp(v), t))
        rb = b.interpret(pmap(np.exp(v + shift), t))
        assert ra.focus.has_focus == rb.focus.has_focus
        if math.isfinite(ra.novelty):
            assert rb.novelty == pytest.approx(ra.novelty, rel=1e-3, abs=1e-3)


def test_bad_parameters():
    for kw, msg in ((dict(gate_z=1.0, cell_z=2.0), "gate_z"), (dict(memory_frames=0.5), "memory_frames"),
                    (dict(gate_z=math.inf), "gate_z"), (dict(min_sigma=0.0), "min_sigma")):
        with pytest.raises(ValueError, match=msg):
            NoveltyInterpreter(**kw)
    with pytest.raises(TypeError, match="PerplexityMap"):
        NoveltyInterpreter().interpret(np.zeros((2, 2)))


def zmap(values, t, kind="predictive_z"):
    return PerplexityMap(np.asarray(values, np.float32), 32, int(t * 100_000_000), kind)


@settings(max_examples=30, deadline=None)
@given(st.floats(1.0, 20.0), st.floats(-50, 50), st.integers(0, 10_000))
def test_z_maps_are_affine_invariant(scale, shift, seed):
    """predictive_z values are used as they are: an affine change of all of them changes nothing."""
    rng = np.random.default_rng(seed)
    base = rng.normal(0.0, 1.0, (25, 4, 5))
    base[15:, 1, 2] += 9.0  # something new
    a, b = NoveltyInterpreter(warmup_s=0.5, min_sigma=1e-6), NoveltyInterpreter(warmup_s=0.5, min_sigma=1e-6)
    for t, v in enumerate(base):
        ra, rb = a.interpret(zmap(v, t)), b.interpret(zmap(v * scale + shift, t))
        assert ra.focus.has_focus == rb.focus.has_focus
        if ra.focus.has_focus:
            np.testing.assert_allclose(ra.focus.xy_px, rb.focus.xy_px)
        if math.isfinite(ra.novelty):
            assert rb.novelty == pytest.approx(ra.novelty, rel=1e-3, abs=1e-3)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 0.6))
def test_novelty_ignores_the_layout_of_cells_and_never_picks_an_empty_one(seed, nan_fraction):
    """The frame novelty (largest z) is the same for any fixed permutation of the cells, and a
    cell without words (NaN) is never accepted, whatever the NaN pattern."""
    rng = np.random.default_rng(seed)
    maps = rng.normal(0.0, 1.0, (20, 5, 6))
    maps[12:, 2, 3] += 8.0
    maps[rng.random(maps.shape) < nan_fraction] = np.nan
    perm = rng.permutation(30)
    a, b = NoveltyInterpreter(warmup_s=0.3), NoveltyInterpreter(warmup_s=0.3)
    for t, v in enumerate(maps):
        ra = a.interpret(zmap(v, t))
        rb = b.interpret(zmap(v.ravel()[perm].reshape(5, 6), t))
        assert not (ra.accepted & np.isnan(v)).any()
        if math.isfinite(ra.novelty):
            assert rb.novelty == pytest.approx(ra.novelty, rel=1e-6, abs=1e-6)
        else:
            assert not math.isfinite(rb.novelty)


def test_the_warm_up_ends_after_its_frames_at_a_high_frame_rate():
    """At 50 frames/s a 1 s warm-up is 50 maps; ``warmup_max_frames=25`` ends it after 25 (the
    novelty preset's, unless a warm-up time is given); at 10 frames/s the time ends it first."""
    from hybridfocus.pipeline import build_bottom_up_pipeline

    rng = np.random.default_rng(0)

    def first_warm(fps, **kw):
        it = NoveltyInterpreter(warmup_s=1.0, **kw)
        for i in range(80):
            r = it.interpret_scores(rng.normal(0, 1, (6, 8)), 32, int(i * 1e9 / fps))
            if not r.warming_up:
                return i
        return None

    assert first_warm(50.0) == 50 and first_warm(50.0, warmup_max_frames=25) == 25
    assert first_warm(10.0) == first_warm(10.0, warmup_max_frames=25) == 10
    assert build_bottom_up_pipeline().interpreter.warmup_max_frames == 25
    assert build_bottom_up_pipeline(warmup_s=1.0).interpreter.warmup_max_frames is None
    with pytest.raises(ValueError, match="warmup_max_frames"):
        NoveltyInterpreter(warmup_max_frames=0)


def test_the_focus_of_a_spread_group_is_where_it_stands_out():
    """One accepted group runs along the top row and down the left column (a channel raised over a
    misregistered strip) with its peak at the far end of the row: the whole group's centroid lies
    in empty image between the two arms; the peak-local centroid (``focus_radius_cells=1``) lies
    within one cell of the peak, weighted towards it."""
    z = np.zeros((6, 8))
    accepted = np.zeros((6, 8), bool)
    accepted[0, :] = accepted[:, 0] = True
    z[accepted] = 3.0
    z[0, 7], z[0, 6] = 12.0, 6.0
    whole = NoveltyInterpreter(focus_group="peak").focus_of(z, accepted, 9.0, 32, 1)[1]
    local = NoveltyInterpreter(focus_group="peak", focus_radius_cells=1).focus_of(z, accepted, 9.0, 32, 1)[1]
    peak_xy = np.array([7 * 32 + 16, 16])
    assert np.hypot(*(whole.xy_px - peak_xy)) > 3 * 32
    # (12 * 240 + 6 * 208 + 0 * 176) / 18 along x: between the peak's and its neighbour's centres
    np.testing.assert_allclose(local.xy_px, [(12 * 240 + 6 * 208) / 18, 16.0])
    np.testing.assert_array_equal(local.region_cells, whole.region_cells)  # the region stays the group's
    with pytest.raises(ValueError, match="focus_radius_cells"):
        NoveltyInterpreter(focus_radius_cells=-1)


def test_the_focus_box_is_the_core_that_stands_out_not_a_frame_wide_group():
    from hybridfocus.focus.interpreter import core_box_xyxy_px

    z = np.full((6, 8), 3.0)  # a young background: every cell above cell_z, one group
    z[2:4, 5:7] = 20.0  # the object
    z[0, 0] = 12.0  # strong too, but not connected to the peak through strong cells
    cells = np.argwhere(np.ones_like(z, bool))
    np.testing.assert_array_equal(core_box_xyxy_px(cells, z, 32, (256, 192)), [160, 64, 224, 128])
    z[4, 7] = 7.0  # a third of the peak, touching the core diagonally: part of it
    np.testing.assert_array_equal(core_box_xyxy_px(cells, z, 32, (256, 192)), [160, 64, 256, 160])
    flat = np.full((6, 8), 4.0)  # nothing stands out inside the group: the group's own box
    np.testing.assert_array_equal(core_box_xyxy_px(cells, flat, 32, (256, 192)), [0, 0, 256, 192])
    neg = np.full((6, 8), -1.0)
    np.testing.assert_array_equal(core_box_xyxy_px(cells[:3], neg, 32, (250, 190)), [0, 0, 96, 32])
    # the interpreter's focus carries the core box, its region stays the whole group
    interp = NoveltyInterpreter(gate_z=5.0, cell_z=2.0)
    groups, focus = interp.focus_of(z, z > 2.0, 20.0, 32, 0)
    assert len(groups) == 1 and len(focus.region_cells) == 48
    np.testing.assert_array_equal(focus.box_xyxy_px, [160, 64, 256, 160])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_core_box_is_the_strong_cells_8_connected_to_the_peak(seed):
    from hybridfocus.focus.interpreter import core_box_xyxy_px
    from hybridfocus.geometry import cells_box_xyxy_px

    rng = np.random.default_rng(seed)
    z = rng.normal(2.0, 4.0, (6, 7))
    cells = np.argwhere(rng.random((6, 7)) < 0.7)
    if not len(cells):
        return
    # reference: a flood fill from the peak over the group's cells at a third of its z or more
    w = z[cells[:, 0], cells[:, 1]]
    k = int(np.argmax(w))
    if len(cells) < 2 or w[k] <= 0:
        expected = cells_box_xyxy_px(cells, 32, None)
    else:
        strong = {tuple(c) for c, v in zip(cells.tolist(), w) if v >= w[k] / 3}
        core, todo = set(), [tuple(cells[k].tolist())]
        while todo:
            r, q = todo.pop()
            if (r, q) not in core:
                core.add((r, q))
                todo += [(r + a, q + b) for a in (-1, 0, 1) for b in (-1, 0, 1) if (r + a, q + b) in strong]
        expected = cells_box_xyxy_px(np.array(sorted(core)), 32, None)
    np.testing.assert_array_equal(core_box_xyxy_px(cells, z, 32, None), expected)
