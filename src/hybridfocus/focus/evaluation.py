"""Scoring a focus against ground truth (L1, numpy only): hits and frame-level AUROC."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["focus_hit", "auroc"]


def focus_hit(mask: np.ndarray, xy_px: np.ndarray | None, radius_px: float = 16.0) -> bool:
    """True when the focus point lies inside ``mask`` dilated by a disc of ``radius_px``.

    Parameters
    ----------
    mask : ndarray, shape (H, W), bool
        Ground-truth object pixels.
    xy_px : ndarray, shape (2,), or None
        Focus point (x, y) in pixels; ``None`` (no focus) is never a hit.
    radius_px : float
        Dilation radius. Pixel (c, r) counts when its centre (c + 0.5, r + 0.5) is within
        ``radius_px`` of the point.
    """
    if xy_px is None:
        return False
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ValueError(f"mask must be 2-D (H, W), got shape {m.shape}")
    x, y = float(xy_px[0]), float(xy_px[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        return False
    r = float(radius_px)
    h, w = m.shape
    c0, c1 = max(0, int(math.floor(x - r - 1))), min(w, int(math.ceil(x + r + 1)))
    r0, r1 = max(0, int(math.floor(y - r - 1))), min(h, int(math.ceil(y + r + 1)))
    if c0 >= c1 or r0 >= r1:
        return False
    win = m[r0:r1, c0:c1]
    if not win.any():
        return False
    rr, cc = np.nonzero(win)
    d2 = (cc + c0 + 0.5 - x) ** 2 + (rr + r0 + 0.5 - y) ** 2
    return bool((d2 <= r * r).any())


def auroc(positive: np.ndarray, negative: np.ndarray) -> float:
    """Area under the ROC curve of scores: P(score_pos > score_neg) + 0.5 P(tie).

    Parameters
    ----------
    positive, negative : array_like, shape (n,), (m,)
        Scores of positive and negative frames.

    Returns
    -------
    float
        NaN when either side is empty.
    """
    p = np.asarray(positive, dtype=np.float64).ravel()
    n = np.asarray(negative, dtype=np.float64).ravel()
    if p.size == 0 or n.size == 0:
        return math.nan
    allv = np.concatenate([p, n])
    order = np.argsort(allv, kind="mergesort")
    ranks = np.empty(allv.size, dtype=np.float64)
    sorted_v = allv[order]
    # average ranks over ties
    i = 0
    while i < allv.size:
        j = i
        while j + 1 < allv.size and sorted_v[j + 1] == sorted_v[i]:
            j += 1
        ranks[order[i : j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    r_pos = ranks[: p.size].sum()
    return float((r_pos - p.size * (p.size + 1) / 2.0) / (p.size * n.size))
