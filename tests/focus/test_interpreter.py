"""Perplexity interpreter on synthetic perplexity maps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hybridfocus.focus import (
    ArgmaxSelector,
    PerplexityInterpreter,
    argmax_focus,
    cell_areas_px,
    label_4connected,
)
from hybridfocus.types import PerplexityMap

S = 32
SEC = 1_000_000_000


def pmap(values, t_s=0.0):
    return PerplexityMap(np.asarray(values, np.float32), S, int(round(t_s * SEC)))


def background(rng, rows=15, cols=20, mu=10.0, sd=1.0):
    return rng.normal(mu, sd, (rows, cols))


def warm(interp, rng, n=5, fps=10.0):
    for i in range(n):
        interp.interpret(pmap(background(rng), i / fps))
    return n / fps


def test_label_4connected_no_diagonals():
    m = np.array([[1, 0, 0], [0, 1, 1], [0, 0, 0], [1, 1, 0]], bool)
    labels, n = label_4connected(m)
    assert n == 3
    assert labels[0, 0] != labels[1, 1]
    assert labels[1, 1] == labels[1, 2]
    assert labels[3, 0] == labels[3, 1] != 0
    assert (labels[~m] == 0).all()


@settings(max_examples=60, deadline=None)
@given(arrays(bool, st.tuples(st.integers(1, 8), st.integers(1, 8))))
def test_label_4connected_matches_scipy(m):
    import scipy.ndimage as ndimage
    ours, n = label_4connected(m)
    ref, n_ref = ndimage.label(m)
    assert n == n_ref
    # same partition: a bijection between labels
    pairs = set(zip(ours[m].tolist(), ref[m].tolist()))
    assert len(pairs) == n
    # numbered 1..n in raster order of their first cell (as scipy numbers them)
    first = [int(v) for v in dict.fromkeys(ours[m].tolist())]
    assert first == list(range(1, n + 1))


def test_cell_areas_clip_at_border():
    a = cell_areas_px((2, 3), 32, (70, 40))
    np.testing.assert_allclose(a, [[1024, 1024, 32 * 6], [8 * 32, 8 * 32, 8 * 6]])
    assert (cell_areas_px((2, 2), 32) == 1024).all()


def test_no_focus_during_warmup_then_finds_object():
    rng = np.random.default_rng(0)
    interp = PerplexityInterpreter(warmup_s=1.0)
    for i in range(10):  # 0.0 .. 0.9 s: warm-up
        res = interp.interpret(pmap(background(rng), i / 10))
        assert res.warming_up and not res.focus.has_focus
    assert not interp.warmed_up_
    v = background(rng)
    v[5:8, 10:13] = 11.5  # +1.5 sigma: inside the band
    res = interp.interpret(pmap(v, 1.0))
    assert interp.warmed_up_ and not res.warming_up
    f = res.focus
    assert f.has_focus and f.source == "bottom_up"
    # centroid of the 3x3 block of cells: x in [320, 416), y in [160, 256)
    assert 320 <= f.xy_px[0] < 416 and 160 <= f.xy_px[1] < 256
    assert f.box_xyxy_px is not None
    assert f.box_xyxy_px[0] <= 320 and f.box_xyxy_px[2] >= 416
    assert {tuple(c) for c in f.region_cells.tolist()} >= {(r, c) for r in range(5, 8) for c in range(10, 13)}
    assert f.score == pytest.approx(res.groups[0].mass)
    assert f.stamp_ns == SEC


def test_running_mean_update_rule():
    interp = PerplexityInterpreter(warmup_s=0.0, warmup_frames=2)
    interp.interpret(pmap(np.full((3, 3), 2.0), 0))
    interp.interpret(pmap(np.full((3, 3), 4.0), 0.1))
    assert not interp.warmed_up_
    interp.interpret(pmap(np.full((3, 3), 8.0), 0.2))
    # warm-up mean = 3 cells-units * 1024; then mu = (3 + 8) / 2 * 1024
    assert interp.mean_ == pytest.approx(5.5 * 1024)
    # warm-up sigma = 1 * 1024; frame std 0 -> sigma^2 = (1024^2 + 0)/2
    assert interp.sigma_ == pytest.approx(1024 / math.sqrt(2))


def test_upper_band_rejects_extreme_cells_and_inf_removes_it():
    rng = np.random.default_rng(1)
    v = background(rng)
    v[2, 2] = 1000.0
    strict = PerplexityInterpreter(warmup_s=0.5, k_hi=2.0)
    warm(strict, rng)
    res = strict.interpret(pmap(v, 1.0))
    assert not res.accepted[2, 2]
    open_top = PerplexityInterpreter(warmup_s=0.5, k_hi=math.inf, min_cells=1)
    warm(open_top, np.random.default_rng(1))
    res = open_top.interpret(pmap(v, 1.0))
    assert res.accepted[2, 2]
    assert tuple(res.groups[0].cells[0]) == (2, 2)


def test_nan_cells_never_accepted_and_all_nan_gives_no_focus():
    rng = np.random.default_rng(2)
    interp = PerplexityInterpreter(warmup_s=0.5)
    warm(interp, rng)
    v = np.full((15, 20), np.nan)
    res = interp.interpret(pmap(v, 1.0))
    assert not res.focus.has_focus and not res.accepted.any()
    assert res.focus.source == "none"


def test_scoring_mass_area_peak():
    rng = np.random.default_rng(3)
    base = background(rng)
    v = background(rng)
    v[5:7, 2:6] = 14.0  # big group, moderate: 8 cells
    v[10, 15] = 18.0  # single peak cell
    results = {}
    for scoring in ("mass", "area", "peak"):
        interp = PerplexityInterpreter(warmup_s=0.0, warmup_frames=1, k_lo=2.5, k_hi=math.inf, scoring=scoring)
        interp.interpret(pmap(base, 0))
        res = interp.interpret(pmap(v, 0.1))
        results[scoring] = res
    assert len(results["mass"].groups[0].cells) == 8
    assert len(results["area"].groups[0].cells) == 8
    assert tuple(results["peak"].groups[0].cells[0]) == (10, 15)
    g = results["mass"].groups
    assert [x.score for x in g] == sorted((x.score for x in g), reverse=True)


def test_min_cells_drops_small_groups():
    rng = np.random.default_rng(4)
    interp = PerplexityInterpreter(warmup_s=0.5, min_cells=2)
    warm(interp, rng)
    v = background(rng, sd=0.0)
    v[4, 4] = 11.5
    res = interp.interpret(pmap(v, 1.0))
    assert res.groups == [] and not res.focus.has_focus


def test_mass_weighted_centroid():
    interp = PerplexityInterpreter(warmup_s=0.0, k_lo=-10, k_hi=math.inf)
    base = np.full((1, 2), np.nan)
    base[0, 0] = 1.0
    interp.interpret(pmap(np.array([[1.0, 3.0]]), 0))
    res = interp.interpret(pmap(np.array([[1.0, 3.0]]), 0.1))
    # centres x = 16, 48, weights 1 and 3 -> 40
    np.testing.assert_allclose(res.focus.xy_px, [40.0, 16.0])


def test_border_cells_clipped_with_image_size():
    interp = PerplexityInterpreter(warmup_s=0.0, k_lo=-10, k_hi=math.inf, image_wh=(40, 20))
    v = np.array([[1.0, 1.0]])
    interp.interpret(pmap(v, 0))
    f = interp.update(pmap(v, 0.1))
    np.testing.assert_allclose(f.box_xyxy_px, [0, 0, 40, 20])
    # areas 32*20 and 8*20: centroid x = (16*640 + 36*160)/800
    assert f.xy_px[0] == pytest.approx((16 * 640 + 36 * 160) / 800)


def test_reset_restarts_warmup():
    rng = np.random.default_rng(5)
    interp = PerplexityInterpreter(warmup_s=0.5)
    warm(interp, rng)
    interp.interpret(pmap(background(rng), 1.0))
    assert interp.warmed_up_
    interp.reset()
    assert not interp.warmed_up_ and math.isnan(interp.mean_) and interp.last_ is None


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"k_lo": 2.0, "k_hi": 1.0}, "k_hi"),
        ({"k_lo": math.nan}, "k_lo"),
        ({"warmup_s": -1.0}, "warmup_s"),
        ({"scoring": "size"}, "scoring"),
        ({"min_cells": 0}, "min_cells"),
        ({"warmup_frames": 0}, "warmup_frames"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PerplexityInterpreter(**kwargs)


def test_interpret_rejects_non_map():
    with pytest.raises(TypeError, match="PerplexityMap"):
        PerplexityInterpreter().interpret(np.zeros((3, 3)))


def test_argmax_focus():
    v = np.full((3, 4), np.nan)
    v[1, 2] = 5.0
    v[0, 0] = 1.0
    f = argmax_focus(pmap(v, 0.5))
    np.testing.assert_allclose(f.xy_px, [80.0, 48.0])
    assert f.score == 5.0 and f.region_cells.tolist() == [[1, 2]]
    assert not argmax_focus(pmap(np.full((2, 2), np.nan))).has_focus
    assert ArgmaxSelector().update(pmap(v)).score == 5.0


@settings(max_examples=40, deadline=None)
@given(arrays(np.float32, (6, 7), elements=st.floats(0.5, 50, width=32)), st.floats(0.1, 2.0), st.floats(0.5, 3.0))
def test_groups_are_accepted_cells_and_within_band(values, k_lo, width):
    interp = PerplexityInterpreter(warmup_s=0.0, k_lo=k_lo, k_hi=k_lo + width)
    interp.interpret(pmap(values, 0))
    res = interp.interpret(pmap(values[::-1], 0.1))
    lo, hi = res.band
    in_groups = {tuple(c) for g in res.groups for c in g.cells.tolist()}
    assert in_groups == {tuple(c) for c in np.argwhere(res.accepted).tolist()}
    for r, c in in_groups:
        assert lo < res.volume[r, c] < hi
    if res.groups:
        assert res.focus.score == res.groups[0].score
        x0, y0, x1, y1 = res.focus.box_xyxy_px
        assert x0 <= res.focus.xy_px[0] <= x1 and y0 <= res.focus.xy_px[1] <= y1


def _group_cells_reference(accepted, volume, cell_size_px, image_wh=None, scoring="mass", min_cells=1):
    """group_cells one component at a time (``labels == lab``): the slow oracle."""
    from hybridfocus.focus.interpreter import FocusGroup, label_4connected
    from hybridfocus.geometry import cell_areas_px, cell_centres_xy_px, cells_box_xyxy_px

    vol = np.asarray(volume, dtype=np.float64)
    acc = np.asarray(accepted, dtype=bool) & np.isfinite(vol)
    labels, n = label_4connected(acc)
    area = cell_areas_px(acc.shape, cell_size_px, image_wh)
    groups = []
    for lab in range(1, n + 1):
        rr, cc = np.nonzero(labels == lab)
        if rr.size < min_cells:
            continue
        v = vol[rr, cc]
        mass = float(v.sum())
        w = v if mass > 0 else np.ones_like(v)
        centroid = (cell_centres_xy_px(rr, cc, cell_size_px, image_wh) * w[:, None]).sum(axis=0) / w.sum()
        cells = np.stack([rr, cc], axis=1).astype(np.int32)
        g_area = float(area[rr, cc].sum())
        peak = float(v.max())
        score = {"mass": mass, "area": g_area, "peak": peak}[scoring]
        groups.append(FocusGroup(cells, mass, g_area, peak, score, centroid,
                                 cells_box_xyxy_px(cells, cell_size_px, image_wh)))
    groups.sort(key=lambda g: (-g.score, -g.mass))
    return groups


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), density=st.floats(0.05, 0.9), scoring=st.sampled_from(["mass", "area", "peak"]),
       min_cells=st.integers(1, 3), clip=st.booleans())
def test_group_cells_matches_the_one_component_at_a_time_oracle(seed, density, scoring, min_cells, clip):
    from hybridfocus.focus.interpreter import group_cells

    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(1, 12)), int(rng.integers(1, 14)))
    acc = rng.random(shape) < density
    vol = rng.normal(1.0, 2.0, shape)
    vol[rng.random(shape) < 0.1] = np.nan
    wh = (shape[1] * 32 - 7, shape[0] * 32 - 20) if clip else None
    got = group_cells(acc, vol, 32, wh, scoring, min_cells)
    want = _group_cells_reference(acc, vol, 32, wh, scoring, min_cells)
    assert len(got) == len(want)
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g.cells, w.cells)
        assert g.cells.dtype == np.int32
        assert (g.mass, g.area_px, g.peak, g.score) == (w.mass, w.area_px, w.peak, w.score)  # bit for bit
        np.testing.assert_array_equal(g.centroid_xy_px, w.centroid_xy_px)
        np.testing.assert_array_equal(g.box_xyxy_px, w.box_xyxy_px)


def test_group_cells_refuses_an_unknown_scoring():
    from hybridfocus.focus.interpreter import group_cells

    with pytest.raises(ValueError, match="scoring"):
        group_cells(np.ones((2, 2), bool), np.ones((2, 2)), 32, scoring="size")
