"""Greedy non-maximum suppression in numpy.

Definition (the one torchvision and ultralytics use): visit boxes by decreasing score (ties:
lower index first); keep a box unless it overlaps an already kept box with IoU strictly
greater than ``iou_threshold``. :func:`batched_nms` does this independently per class.
IoU of two boxes whose union has zero area is 0.
"""

from __future__ import annotations

import numpy as np

__all__ = ["box_iou", "nms", "batched_nms"]


def _boxes(name: str, boxes: np.ndarray) -> np.ndarray:
    b = np.asarray(boxes, dtype=np.float64)
    if b.ndim != 2 or b.shape[1] != 4:
        raise ValueError(f"{name} must have shape (n, 4) (x0, y0, x1, y1), got {b.shape}")
    return b


def box_iou(boxes_a: np.ndarray, boxes_b: np.ndarray) -> np.ndarray:
    """Pairwise intersection over union.

    Parameters
    ----------
    boxes_a : ndarray, shape (n, 4)
        Boxes (x0, y0, x1, y1), any real dtype.
    boxes_b : ndarray, shape (m, 4)
        Boxes (x0, y0, x1, y1).

    Returns
    -------
    ndarray, shape (n, m), float64
        IoU in [0, 1]; 0 where the union has zero area.
    """
    a = _boxes("boxes_a", boxes_a)
    b = _boxes("boxes_b", boxes_b)
    area_a = np.clip(a[:, 2] - a[:, 0], 0, None) * np.clip(a[:, 3] - a[:, 1], 0, None)
    area_b = np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)
    iw = np.clip(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    ih = np.clip(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = iw * ih
    union = area_a[:, None] + area_b[None, :] - inter
    out = np.zeros_like(inter)
    np.divide(inter, union, out=out, where=union > 0)
    return out


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float = 0.5) -> np.ndarray:
    """Greedy NMS over all boxes (class agnostic).

    Parameters
    ----------
    boxes : ndarray, shape (n, 4)
        Boxes (x0, y0, x1, y1).
    scores : ndarray, shape (n,)
        Scores; higher is better.
    iou_threshold : float
        A box is suppressed when its IoU with a kept box is > this value.

    Returns
    -------
    ndarray, shape (k,), int64
        Indices of the kept boxes, by decreasing score.
    """
    b = _boxes("boxes", boxes)
    s = np.asarray(scores, dtype=np.float64)
    if s.shape != (b.shape[0],):
        raise ValueError(f"scores must have shape ({b.shape[0]},), got {s.shape}")
    if not np.isfinite(iou_threshold):
        raise ValueError(f"iou_threshold must be finite, got {iou_threshold}")
    order = np.argsort(-s, kind="stable")
    keep: list[int] = []
    x0, y0, x1, y1 = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    areas = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    while order.size:
        i = int(order[0])
        keep.append(i)
        rest = order[1:]
        iw = np.clip(np.minimum(x1[i], x1[rest]) - np.maximum(x0[i], x0[rest]), 0, None)
        ih = np.clip(np.minimum(y1[i], y1[rest]) - np.maximum(y0[i], y0[rest]), 0, None)
        inter = iw * ih
        union = areas[i] + areas[rest] - inter
        iou = np.zeros_like(inter)
        np.divide(inter, union, out=iou, where=union > 0)
        order = rest[iou <= iou_threshold]
    return np.asarray(keep, dtype=np.int64)


def batched_nms(
    boxes: np.ndarray,
    scores: np.ndarray,
    class_ids: np.ndarray,
    iou_threshold: float = 0.5,
) -> np.ndarray:
    """Greedy NMS applied separately within each class.

    Parameters
    ----------
    boxes : ndarray, shape (n, 4)
        Boxes (x0, y0, x1, y1).
    scores : ndarray, shape (n,)
        Scores.
    class_ids : ndarray, shape (n,), integer
        Class of each box; boxes of different classes never suppress each other.
    iou_threshold : float
        Suppression threshold (strictly greater suppresses).

    Returns
    -------
    ndarray, shape (k,), int64
        Indices of kept boxes, by decreasing score (ties: lower index first).
    """
    b = _boxes("boxes", boxes)
    s = np.asarray(scores, dtype=np.float64)
    c = np.asarray(class_ids)
    if s.shape != (b.shape[0],) or c.shape != (b.shape[0],):
        raise ValueError(
            f"scores and class_ids must have shape ({b.shape[0]},), got {s.shape} and {c.shape}"
        )
    kept = [np.flatnonzero(c == k)[nms(b[c == k], s[c == k], iou_threshold)] for k in np.unique(c)]
    if not kept:
        return np.zeros(0, dtype=np.int64)
    idx = np.concatenate(kept)
    return idx[np.lexsort((idx, -s[idx]))].astype(np.int64)
