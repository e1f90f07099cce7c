"""Geometry for the hybrid focus: known-object coverage of cells, candidate regions, boxes (L1, numpy only)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validation import check_int, check_nonneg
from ..types import Detections
from ..geometry import cell_areas_px
from .interpreter import FocusGroup

__all__ = ["known_coverage", "group_coverage", "Region", "merge_regions", "boxes_meet", "points_in_boxes", "best_detection", "inside_image"]


def known_coverage(
    boxes_xyxy_px: np.ndarray,
    grid_shape: tuple[int, int],
    cell_size_px: int,
    image_wh: tuple[int, int] | None = None,
    margin_px: float = 0.0,
) -> np.ndarray:
    """Fraction of every cell covered by the union of boxes.

    Parameters
    ----------
    boxes_xyxy_px : ndarray, shape (k, 4), float
        Boxes (x0, y0, x1, y1), pixels; rounded outwards to whole pixels.
    grid_shape : (rows, cols)
        Cell grid.
    cell_size_px : int
        Cell edge length s.
    image_wh : (width, height), optional
        Image size: cells are clipped to it (default: the grid's extent, rows*s x cols*s).
    margin_px : float
        Grow every box by this much on each side first.

    Returns
    -------
    ndarray, shape (rows, cols), float64
        Covered area / cell area, in [0, 1] (0 for cells outside the image).
    """
    rows, cols = (int(v) for v in grid_shape)
    s = check_int("cell_size_px", cell_size_px, minimum=1)
    m = check_nonneg("margin_px", margin_px)
    boxes = np.asarray(boxes_xyxy_px, dtype=np.float64).reshape(-1, 4)
    w, h = (cols * s, rows * s) if image_wh is None else (min(int(image_wh[0]), cols * s), min(int(image_wh[1]), rows * s))
    if boxes.shape[0] == 0 or rows == 0 or cols == 0:
        return np.zeros((rows, cols))
    mask = np.zeros((rows * s, cols * s), dtype=bool)
    for x0, y0, x1, y1 in boxes:
        if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
            continue
        c0, r0 = max(int(math.floor(x0 - m)), 0), max(int(math.floor(y0 - m)), 0)
        c1, r1 = min(int(math.ceil(x1 + m)), w), min(int(math.ceil(y1 + m)), h)
        if c1 > c0 and r1 > r0:
            mask[r0:r1, c0:c1] = True
    covered = mask.reshape(rows, s, cols, s).sum(axis=(1, 3), dtype=np.float64)
    area = cell_areas_px((rows, cols), s, (w, h))
    out = np.zeros((rows, cols))
    np.divide(covered, area, out=out, where=area > 0)
    return np.clip(out, 0.0, 1.0)


def group_coverage(cells: np.ndarray, coverage: np.ndarray, weights: np.ndarray | None = None) -> float:
    """Weighted mean coverage of a group's cells.

    Parameters
    ----------
    cells : ndarray, shape (m, 2), int
        (row, col) of the group.
    coverage : ndarray, shape (rows, cols), float
        Per-cell coverage (see :func:`known_coverage`).
    weights : ndarray, shape (rows, cols), optional
        Per-cell weights (the interpreter's volumes: the group's perplexity mass); NaN or
        non-positive weights fall back to equal weights for the whole group.

    Returns
    -------
    float
        In [0, 1]; 0 for an empty group.
    """
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if c.shape[0] == 0:
        return 0.0
    rows, cols = coverage.shape
    inside = (c[:, 0] >= 0) & (c[:, 0] < rows) & (c[:, 1] >= 0) & (c[:, 1] < cols)
    cov = np.zeros(c.shape[0])
    cov[inside] = coverage[c[inside, 0], c[inside, 1]]
    w = np.ones(c.shape[0])
    if weights is not None and weights.shape == coverage.shape:
        ww = np.zeros(c.shape[0])
        ww[inside] = weights[c[inside, 0], c[inside, 1]]
        if np.all(np.isfinite(ww)) and np.all(ww > 0):
            w = ww
    return float(np.dot(cov, w) / w.sum())


def points_in_boxes(points: np.ndarray, boxes: np.ndarray, margin: float) -> np.ndarray:
    """(m,) bool: which points lie in any of the boxes grown by ``margin``."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    x, y = p[:, 0:1], p[:, 1:2]
    hit = (x >= b[:, 0] - margin) & (x <= b[:, 2] + margin) & (y >= b[:, 1] - margin) & (y <= b[:, 3] + margin)
    return hit.any(axis=1)


def inside_image(xy: np.ndarray, image_wh: tuple[int, int]) -> bool:
    return bool(0.0 <= xy[0] < image_wh[0] and 0.0 <= xy[1] < image_wh[1])


@dataclass(frozen=True, eq=False)
class Region:
    """Nearby free candidate groups taken together."""

    cells: np.ndarray
    score: float
    xy: np.ndarray
    box: np.ndarray


def boxes_meet(a: np.ndarray, b: np.ndarray, gap: float = 0.0) -> bool:
    return bool(a[0] <= b[2] + gap and b[0] <= a[2] + gap and a[1] <= b[3] + gap and b[1] <= a[3] + gap)


def union_regions(parts: list[Region]) -> Region:
    w = np.array([max(p.score, 0.0) for p in parts])
    w = w / w.sum() if w.sum() > 0 else np.full(len(parts), 1.0 / len(parts))
    boxes = np.stack([p.box for p in parts])
    return Region(
        cells=np.concatenate([p.cells for p in parts]).astype(np.int32),
        score=float(sum(p.score for p in parts)),
        xy=np.sum([wi * p.xy for wi, p in zip(w, parts)], axis=0),
        box=np.concatenate([boxes[:, :2].min(axis=0), boxes[:, 2:].max(axis=0)]),
    )


def merge_regions(groups: list[FocusGroup], merge_px: float | None) -> list[Region]:
    """Join groups whose boxes are at most ``merge_px`` apart (union-find); strongest region first."""
    regions = [Region(g.cells, float(g.score), g.centroid_xy_px.astype(np.float64), g.box_xyxy_px.astype(np.float64)) for g in groups]
    if merge_px is None or len(regions) < 2:
        return regions
    parent = list(range(len(regions)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(regions)):
        for j in range(i + 1, len(regions)):
            if boxes_meet(regions[i].box, regions[j].box, float(merge_px)):
                parent[root(j)] = root(i)
    clusters: dict[int, list[Region]] = {}
    for i, r in enumerate(regions):
        clusters.setdefault(root(i), []).append(r)
    merged = [c[0] if len(c) == 1 else union_regions(c) for c in clusters.values()]
    return sorted(merged, key=lambda r: -r.score)


def best_detection(dets: Detections, box: np.ndarray) -> int | None:
    """Index of the detection whose box overlaps ``box`` (4,) the most (the first on ties); None without detections."""
    if not len(dets):
        return None
    b = dets.xyxy.astype(np.float64)
    iw = np.clip(np.minimum(b[:, 2], box[2]) - np.maximum(b[:, 0], box[0]), 0, None)
    ih = np.clip(np.minimum(b[:, 3], box[3]) - np.maximum(b[:, 1], box[1]), 0, None)
    return int(np.argmax(iw * ih - 1e-9 * np.arange(len(dets))))
