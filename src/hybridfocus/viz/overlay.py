"""Overlay drawing: perplexity heat map, accepted cells, focus marker, text (L3, OpenCV lazily).

Every drawing function has the shape ``annotate(scene, x) -> scene``: it draws ``x`` onto a
copy of ``scene`` (H x W x 3 uint8 BGR) and returns the copy, or draws in place when
``inplace=True``.
"""

from __future__ import annotations

import math

from functools import lru_cache
from typing import Any, Sequence

import numpy as np

from .._stats import percentiles
from .._validation import check_image_bgr
from ..types import FocusPoint, PerplexityMap

__all__ = [
    "pixel_coords",
    "draw_detections",
    "draw_box",
    "draw_heatmap",
    "draw_cells",
    "draw_focus",
    "draw_text",
    "annotate",
    "render_step",
    "apply_colormap",
    "score_map_rgb",
    "FOCUS_COLOURS",
]

#: marker colour per focus source, BGR
FOCUS_COLOURS = {
    "bottom_up": (0, 255, 255),
    "top_down": (255, 160, 0),
    "hybrid": (0, 0, 255),
    "none": (160, 160, 160),
}


def _cv2():
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        raise ImportError("drawing overlays needs OpenCV: pip install opencv-python-headless") from exc
    return cv2


@lru_cache(maxsize=16)
def _colormap_lut(colormap: int) -> np.ndarray:
    cv2 = _cv2()
    lut = cv2.applyColorMap(np.arange(256, dtype=np.uint8).reshape(256, 1), colormap)[:, 0, :].copy()
    lut.setflags(write=False)
    return lut


def apply_colormap(u8: np.ndarray, colormap: int) -> np.ndarray:
    """``cv2.applyColorMap(u8, colormap)`` from a cached 256-entry table.

    OpenCV builds the colormap's table on every call (about 0.8 ms, whatever the image size): for
    a score map of a few hundred cells per frame that is most of the drawing's cost.

    Parameters
    ----------
    u8 : ndarray, shape (H, W), uint8
    colormap : int
        An OpenCV colormap (``cv2.COLORMAP_*``).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8, BGR
    """
    return _colormap_lut(int(colormap))[np.asarray(u8, dtype=np.uint8)]


def score_map_rgb(values: np.ndarray) -> np.ndarray:
    """A score map as a small image for a viewer: one pixel a cell, magma over the map's 2nd..98th
    percentile, cells without a score black.

    Parameters
    ----------
    values : ndarray, shape (rows, cols), float

    Returns
    -------
    ndarray, shape (rows, cols, 3), uint8, RGB
    """
    cv2 = _cv2()
    v = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(v)
    u8 = np.zeros(v.shape, np.uint8)
    if ok.any():
        lo, hi = percentiles(v[ok], (2.0, 98.0))
        u8[ok] = np.clip((v[ok] - lo) / max(hi - lo, 1e-9) * 255, 0, 255).astype(np.uint8)
    rgb = apply_colormap(u8, cv2.COLORMAP_MAGMA)[:, :, ::-1].copy()
    rgb[~ok] = 0
    return rgb


def _target(scene: np.ndarray, inplace: bool) -> np.ndarray:
    check_image_bgr("scene", scene)
    return scene if inplace else scene.copy()


def draw_heatmap(
    scene: np.ndarray, pmap: PerplexityMap, alpha: float = 0.35, colormap: int | None = None, inplace: bool = False
) -> np.ndarray:
    """Blend the perplexity map, with Sunshine's normalisation, over the scene.

    Parameters
    ----------
    scene : ndarray, shape (H, W, 3), uint8
        BGR image the map belongs to.
    pmap : PerplexityMap
        Per-cell perplexity; its grid must cover the image (ceil(H/s) x ceil(W/s) cells).
    alpha : float
        Opacity of the heat map over cells with words; cells without words stay untinted.
    colormap : int, optional
        OpenCV colormap (default ``cv2.COLORMAP_INFERNO``).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
    """
    cv2 = _cv2()
    out = _target(scene, inplace)
    h, w = out.shape[:2]
    s = pmap.cell_size_px
    rows, cols = pmap.shape
    if rows * s < h or cols * s < w:
        raise ValueError(f"perplexity grid {rows}x{cols} of {s}px cells does not cover a {w}x{h} image")
    norm = (pmap.normalized() * 255).astype(np.uint8)
    valid = np.isfinite(pmap.values)
    cmap = cv2.COLORMAP_INFERNO if colormap is None else colormap
    colour = apply_colormap(norm, cmap)  # rows x cols x 3
    if valid.any():
        # cells to pixels by OpenCV's exact nearest neighbour (pixel x takes cell floor((x + 0.5) / s):
        # each cell's s x s block, as repeating it would give, at a thirtieth of numpy's cost), and
        # the blend kept where there are words by a masked copy (numpy's boolean indexing of a
        # frame took most of a frame's drawing time)
        size = (cols * s, rows * s)
        big = np.ascontiguousarray(cv2.resize(colour, size, interpolation=cv2.INTER_NEAREST_EXACT)[:h, :w])
        mask = np.ascontiguousarray(
            cv2.resize(valid.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST_EXACT)[:h, :w])
        blend = cv2.addWeighted(out, 1.0 - alpha, big, alpha, 0.0)
        res = cv2.copyTo(blend, mask, out)
        if res is not out:  # a scene that is not one contiguous block is copied back
            np.copyto(out, res)
    return out


def draw_cells(
    scene: np.ndarray,
    cells: np.ndarray,
    cell_size_px: int,
    colour: tuple[int, int, int] = (0, 255, 0),
    thickness: int = 1,
    inplace: bool = False,
) -> np.ndarray:
    """Outline cells.

    Parameters
    ----------
    cells : ndarray, shape (m, 2), int, or shape (rows, cols), bool
        (row, col) pairs, or a boolean mask over the grid.
    cell_size_px : int
        Cell edge length.
    """
    cv2 = _cv2()
    out = _target(scene, inplace)
    c = np.asarray(cells)
    if c.dtype == bool:
        c = np.argwhere(c)
    s = int(cell_size_px)
    for r, col in c.reshape(-1, 2):
        cv2.rectangle(out, (int(col) * s, int(r) * s), (int(col + 1) * s - 1, int(r + 1) * s - 1), colour, thickness)
    return out


def pixel_coords(values: Sequence[float], image: np.ndarray, what: str) -> list[int]:
    """Coordinates rounded to pixels for OpenCV: far off the image clipped (OpenCV takes int32 only
    and draws nothing out there anyway); a non-finite one is a ValueError naming ``what``."""
    v = [float(x) for x in values]
    if not all(np.isfinite(v)):
        raise ValueError(f"{what} must be finite pixel coordinates, got {v}")
    lim = 4 * max(image.shape[:2]) + 1000
    return [int(round(min(max(x, -lim), lim))) for x in v]


def draw_focus(scene: np.ndarray, focus: FocusPoint, radius: int = 14, inplace: bool = False) -> np.ndarray:
    """Draw the focus: its region's box, a ring and a cross at the focus point, and its label."""
    cv2 = _cv2()
    out = _target(scene, inplace)
    if not focus.has_focus:
        return out
    colour = FOCUS_COLOURS.get(focus.source, (255, 255, 255))
    if focus.box_xyxy_px is not None:
        x0, y0, x1, y1 = pixel_coords(focus.box_xyxy_px, out, "the focus box")
        cv2.rectangle(out, (x0, y0), (max(x0, x1 - 1), max(y0, y1 - 1)), colour, 2)
    x, y = pixel_coords(focus.xy_px, out, "the focus point")
    cv2.circle(out, (x, y), radius, (0, 0, 0), 4, cv2.LINE_AA)
    cv2.circle(out, (x, y), radius, colour, 2, cv2.LINE_AA)
    cv2.drawMarker(out, (x, y), colour, cv2.MARKER_CROSS, radius, 2)
    if focus.label:
        draw_text(out, [focus.label], origin=(x + radius + 4, y), inplace=True)
    return out


#: colours of the hybrid overlay, BGR
DETECTION_COLOUR = (255, 160, 0)
SUPPRESSED_COLOUR = (200, 200, 200)
PREDICTION_COLOUR = (255, 255, 0)


def draw_box(
    scene: np.ndarray,
    box_xyxy_px: Sequence[float],
    colour: tuple[int, int, int] = PREDICTION_COLOUR,
    thickness: int = 1,
    label: str = "",
    inplace: bool = False,
) -> np.ndarray:
    """Outline a box (x0, y0, x1, y1) in pixels, optionally with a label above it."""
    cv2 = _cv2()
    out = _target(scene, inplace)
    x0, y0, x1, y1 = pixel_coords(box_xyxy_px, out, "box_xyxy_px")
    cv2.rectangle(out, (x0, y0), (max(x0, x1 - 1), max(y0, y1 - 1)), colour, thickness)
    if label:
        draw_text(out, [label], origin=(x0 + 2, max(12, y0 - 4)), scale=0.4, colour=colour, inplace=True)
    return out


def draw_detections(
    scene: np.ndarray, detections: Any, colour: tuple[int, int, int] = DETECTION_COLOUR, inplace: bool = False
) -> np.ndarray:
    """Draw detector boxes with ``class confidence`` labels.

    Parameters
    ----------
    detections : hybridfocus.types.Detections
        Boxes in the scene's pixels.
    """
    out = _target(scene, inplace)
    for box, label, conf in zip(detections.xyxy, detections.labels, detections.confidence):
        draw_box(out, box, colour, 2, f"{label} {float(conf):.2f}", inplace=True)
    return out


def draw_text(
    scene: np.ndarray,
    lines: Sequence[str],
    origin: tuple[int, int] = (8, 20),
    scale: float = 0.5,
    colour: tuple[int, int, int] = (255, 255, 255),
    inplace: bool = False,
) -> np.ndarray:
    """Write lines of text (white on a black outline) starting at ``origin`` (x, y of the first baseline)."""
    cv2 = _cv2()
    out = _target(scene, inplace)
    x, y = origin
    step = int(round(22 * scale / 0.5))
    for i, line in enumerate(lines):
        p = (int(x), int(y + i * step))
        cv2.putText(out, str(line), p, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, str(line), p, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
    return out


def annotate(scene: np.ndarray, x: Any, inplace: bool = False) -> np.ndarray:
    """Draw whatever ``x`` is: a PerplexityMap (heat map), a FocusPoint (marker), an
    Interpretation (accepted cells and focus), or a pipeline StepResult (everything)."""
    from ..focus.interpreter import Interpretation

    if isinstance(x, PerplexityMap):
        return draw_heatmap(scene, x, inplace=inplace)
    if isinstance(x, FocusPoint):
        return draw_focus(scene, x, inplace=inplace)
    if isinstance(x, Interpretation):
        out = _target(scene, inplace)
        if x.accepted.size and x.cell_size_px:
            draw_cells(out, x.accepted, x.cell_size_px, inplace=True)
        return draw_focus(out, x.focus, inplace=True)
    if hasattr(x, "focus") and hasattr(x, "perplexity") and hasattr(x, "timings_ms"):
        return render_step(scene, x, inplace=inplace)
    raise TypeError(f"do not know how to draw a {type(x).__name__}")


def render_step(scene: np.ndarray, step: Any, inplace: bool = False, text: bool = True, timing: bool = True) -> np.ndarray:
    """Draw one pipeline step: heat map of its perplexity map, accepted cells, focus, and a status line.

    For a hybrid step (one with a ``hybrid`` :class:`~hybridfocus.focus.hybrid.HybridDecision`)
    also the detections (orange when fresh, grey when carried over by the ego-motion), the
    candidates suppressed as known objects, the predicted ROI of the previous target (cyan) and
    the decision in the status line.

    Parameters
    ----------
    scene : ndarray, shape (H, W, 3), uint8
        The frame (BGR).
    step : hybridfocus.pipeline.StepResult
        The pipeline's result for this frame.
    inplace : bool
        Draw into ``scene`` instead of a copy.
    text : bool
        Draw the status line (frame, time, focus source or decision).
    timing : bool
        End the status line with the loop's milliseconds for this frame (a wall-clock time);
        False ends it with the frame's novelty instead, so that a file input's overlay video is
        the same in every run.
    """
    out = _target(scene, inplace)
    pmap = step.perplexity
    if pmap is not None:
        draw_heatmap(out, pmap, inplace=True)
        interp = step.interpretation
        if interp is not None and interp.accepted.size and interp.accepted.any():
            draw_cells(out, interp.accepted, pmap.cell_size_px, inplace=True)
    hybrid = getattr(step, "hybrid", None)
    if hybrid is not None:
        _draw_hybrid(out, hybrid)
    draw_focus(out, step.focus, inplace=True)
    if text:
        t_s = step.stamp_ns * 1e-9
        state = "warm-up" if (step.interpretation is not None and step.interpretation.warming_up) else step.focus.source
        if hybrid is not None:
            state = f"{state}: {hybrid.decision}" + (f" ({step.focus.label})" if step.focus.label else "")
        if timing:
            tail = f"{step.timings_ms.get('total', float('nan')):.1f} ms"
        else:
            z = float(getattr(step, "novelty", float("nan")))
            tail = f"novelty {z:.1f}" if math.isfinite(z) else ""
        draw_text(out, [f"frame {step.frame_index}  t={t_s:.2f}s  {state}  {tail}".rstrip()], inplace=True)
    return out


def _draw_hybrid(out: np.ndarray, hybrid: Any) -> None:
    """Detections (fresh or carried over), suppressed candidates and the predicted ROI of a HybridDecision."""
    dets = hybrid.detections
    if dets is not None and len(dets):
        stale = hybrid.detections_age > 0
        draw_detections(out, dets, SUPPRESSED_COLOUR if stale else DETECTION_COLOUR, inplace=True)
    for g, sup in zip(hybrid.candidates, hybrid.suppressed):
        if sup:
            draw_box(out, g.box_xyxy_px, SUPPRESSED_COLOUR, 1, "known", inplace=True)
    if hybrid.predicted_box_xyxy_px is not None and np.all(np.isfinite(hybrid.predicted_box_xyxy_px)):
        draw_box(out, hybrid.predicted_box_xyxy_px, PREDICTION_COLOUR, 1, "predicted", inplace=True)
