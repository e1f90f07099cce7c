"""Overlay drawing."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cv2  # noqa: F401  (a hard dependency: fail, never skip)

from hybridfocus.focus import PerplexityInterpreter  # noqa: E402
from hybridfocus.types import FocusPoint, PerplexityMap  # noqa: E402
from hybridfocus.viz import annotate, draw_cells, draw_focus, draw_heatmap, draw_text  # noqa: E402


def scene(w=128, h=96):
    return np.full((h, w, 3), 100, np.uint8)


def test_heatmap_tints_only_cells_with_words_and_keeps_input():
    img = scene()
    v = np.full((3, 4), np.nan, np.float32)
    v[0, 0], v[2, 3] = 1.0, 9.0
    out = draw_heatmap(img, PerplexityMap(v, 32, 0))
    assert (img == 100).all()  # not modified
    assert out.shape == img.shape and out.dtype == np.uint8
    assert (out[40:60, 40:60] == 100).all()  # NaN cell untouched
    assert not np.array_equal(out[70, 110], out[10, 10])  # high vs low perplexity differ


def test_heatmap_handles_partial_border_cells_and_rejects_small_grids():
    img = scene(100, 70)
    out = draw_heatmap(img, PerplexityMap(np.ones((3, 4), np.float32), 32, 0))
    assert out.shape == img.shape
    with pytest.raises(ValueError, match="does not cover"):
        draw_heatmap(img, PerplexityMap(np.ones((2, 2), np.float32), 32, 0))


def _heatmap_reference(img, pmap, alpha=0.35):
    """Each cell's colour repeated over its s x s pixels, blended where the cell has words."""
    import cv2

    from hybridfocus.viz.overlay import apply_colormap

    h, w = img.shape[:2]
    s = pmap.cell_size_px
    colour = apply_colormap((pmap.normalized() * 255).astype(np.uint8), cv2.COLORMAP_INFERNO)
    big = np.repeat(np.repeat(colour, s, axis=0), s, axis=1)[:h, :w]
    mask = np.repeat(np.repeat(np.isfinite(pmap.values), s, axis=0), s, axis=1)[:h, :w]
    out = img.copy()
    out[mask] = cv2.addWeighted(img, 1.0 - alpha, np.ascontiguousarray(big), alpha, 0.0)[mask]
    return out


@pytest.mark.parametrize("cell,wh", [(32, (640, 480)), (24, (250, 130)), (7, (50, 29)), (1, (9, 5)), (48, (100, 96))])
def test_heatmap_matches_a_repeat_and_blend_reference(cell, wh):
    rng = np.random.default_rng(cell)
    w, h = wh
    img = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    v = rng.random((-(-h // cell), -(-w // cell))).astype(np.float32)
    v[rng.random(v.shape) < 0.3] = np.nan
    pmap = PerplexityMap(v, cell, 0)
    np.testing.assert_array_equal(draw_heatmap(img, pmap), _heatmap_reference(img, pmap))
    # in place, also on a view that is not one contiguous block
    big = rng.integers(0, 256, (h, w + 7, 3), dtype=np.uint8)
    view = big[:, 3:3 + w]
    ref = _heatmap_reference(view.copy(), pmap)
    assert draw_heatmap(view, pmap, inplace=True) is view
    np.testing.assert_array_equal(view, ref)


def test_cells_focus_text():
    img = scene()
    out = draw_cells(img, np.array([[1, 1]]), 32)
    assert (out[32, 32:64] == (0, 255, 0)).all()
    f = FocusPoint(np.array([64.0, 48.0]), 1.0, "bottom_up", 0, box_xyxy_px=np.array([32, 32, 96, 64.0]), label="x")
    out = draw_focus(img, f)
    assert not np.array_equal(out, img)
    assert np.array_equal(draw_focus(img, FocusPoint.none(0)), img)
    out = draw_text(img, ["hello"])
    assert not np.array_equal(out, img)
    inplace = img.copy()
    assert draw_text(inplace, ["x"], inplace=True) is inplace


def test_annotate_dispatch():
    rng = np.random.default_rng(0)
    interp = PerplexityInterpreter(warmup_s=0.0, k_lo=0.5, k_hi=math.inf)
    interp.interpret(PerplexityMap(rng.random((3, 4)).astype(np.float32), 32, 0))
    res = interp.interpret(PerplexityMap(rng.random((3, 4)).astype(np.float32), 32, 1))
    img = scene()
    assert not np.array_equal(annotate(img, res), img)
    assert annotate(img, res.focus).shape == img.shape
    with pytest.raises(TypeError, match="draw"):
        annotate(img, 3)
    with pytest.raises(TypeError, match="numpy array"):
        annotate([[1]], res.focus)


@pytest.mark.parametrize("name", ["COLORMAP_MAGMA", "COLORMAP_INFERNO", "COLORMAP_JET"])
def test_cached_colormap_is_opencvs(name):
    import cv2

    from hybridfocus.viz import apply_colormap

    u8 = np.random.default_rng(0).integers(0, 256, (15, 20), dtype=np.uint8)
    cmap = getattr(cv2, name)
    np.testing.assert_array_equal(apply_colormap(u8, cmap), cv2.applyColorMap(u8, cmap))


def test_far_off_coordinates_are_clipped_and_non_finite_ones_named():
    from hybridfocus.viz.overlay import draw_box, draw_focus

    img = np.zeros((48, 64, 3), np.uint8)
    far = FocusPoint(np.array([1e10, -1e12]), 3.0, "bottom_up", 0, box_xyxy_px=np.array([1e10, 0.0, 2e10, 5.0]))
    out = draw_focus(img, far)  # OpenCV's "Can't parse 'center'" before
    assert out.shape == img.shape and not out.any()  # nothing of it lies in the image
    assert draw_box(img, [10, 10, 1e15, 20]).any()  # the box's near edge is drawn
    with pytest.raises(ValueError, match="box_xyxy_px must be finite"):
        draw_box(img, [0, 0, float("nan"), 5])
