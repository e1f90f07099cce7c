"""Overlay drawing: perplexity heat map, accepted cells, focus marker, text (L3, OpenCV lazily).

Every drawing function has the shape ``annotate(scene, x) -> scene``: it draws ``x`` onto a
copy of ``scene`` (H x W x 3 uint8 BGR) and returns the copy, or draws in place when
``inplace=True``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .._validation import check_image_bgr
from ..types import FocusPoint, PerplexityMap

__all__ = [
    "draw_heatmap",
    "draw_cells",
    "draw_focus",
    "draw_text",
    "annotate",
    "render_step",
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
    colour = cv2.applyColorMap(norm, cmap)  # rows x cols x 3
    big = np.repeat(np.repeat(colour, s, axis=0), s, axis=1)[:h, :w]
    mask = np.repeat(np.repeat(valid, s, axis=0), s, axis=1)[:h, :w]
    if mask.any():
        blend = cv2.addWeighted(out, 1.0 - alpha, big, alpha, 0.0)
        out[mask] = blend[mask]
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


def draw_focus(scene: np.ndarray, focus: FocusPoint, radius: int = 14, inplace: bool = False) -> np.ndarray:
    """Draw the focus: its region's box, a ring and a cross at the focus point, and its label."""
    cv2 = _cv2()
    out = _target(scene, inplace)
    if not focus.has_focus:
        return out
    colour = FOCUS_COLOURS.get(focus.source, (255, 255, 255))
    if focus.box_xyxy_px is not None:
        x0, y0, x1, y1 = (int(round(v)) for v in focus.box_xyxy_px)
        cv2.rectangle(out, (x0, y0), (max(x0, x1 - 1), max(y0, y1 - 1)), colour, 2)
    x, y = (int(round(v)) for v in focus.xy_px)
    cv2.circle(out, (x, y), radius, (0, 0, 0), 4, cv2.LINE_AA)
    cv2.circle(out, (x, y), radius, colour, 2, cv2.LINE_AA)
    cv2.drawMarker(out, (x, y), colour, cv2.MARKER_CROSS, radius, 2)
    if focus.label:
        draw_text(out, [focus.label], origin=(x + radius + 4, y), inplace=True)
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


def render_step(scene: np.ndarray, step: Any, inplace: bool = False, text: bool = True) -> np.ndarray:
    """Draw one pipeline step: heat map of its perplexity map, accepted cells, focus, and a status line.

    Parameters
    ----------
    scene : ndarray, shape (H, W, 3), uint8
        The frame (BGR).
    step : hybridfocus.pipeline.StepResult
        The pipeline's result for this frame.
    """
    out = _target(scene, inplace)
    pmap = step.perplexity
    if pmap is not None:
        draw_heatmap(out, pmap, inplace=True)
        interp = step.interpretation
        if interp is not None and interp.accepted.size and interp.accepted.any():
            draw_cells(out, interp.accepted, pmap.cell_size_px, inplace=True)
    draw_focus(out, step.focus, inplace=True)
    if text:
        t_s = step.stamp_ns * 1e-9
        state = "warm-up" if (step.interpretation is not None and step.interpretation.warming_up) else step.focus.source
        total = step.timings_ms.get("total", float("nan"))
        draw_text(out, [f"frame {step.frame_index}  t={t_s:.2f}s  {state}  {total:.1f} ms"], inplace=True)
    return out
