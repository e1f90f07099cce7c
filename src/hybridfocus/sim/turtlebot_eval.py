"""Scoring a semantic map against the simulator's ground truth (L1, numpy only)."""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from .._validation import check_positive

__all__ = ["evaluate_landmarks"]


def evaluate_landmarks(
    landmarks: Sequence[dict],
    truth: Sequence[dict],
    *,
    in_view: Iterable[str] | None = None,
    match_radius_m: float = 0.5,
) -> dict:
    """Match landmarks to true objects (same class, one to one, nearest first) and score them.

    Parameters
    ----------
    landmarks : sequence of dict
        ``{class, x_m, y_m, ...}`` per landmark (e.g. :meth:`Landmark.to_dict`).
    truth : sequence of dict
        ``{name, class, x_m, y_m}`` per true object.
    in_view : iterable of str, optional
        Names of the objects that were in view (default: all).
    match_radius_m : float
        Largest distance at which a landmark counts as mapping an object.

    Returns
    -------
    dict
        ``objects`` (per true object: name, class, in_view, mapped, error_m, landmark index),
        ``mean_error_m``, ``max_error_m`` (over mapped objects; NaN if none), ``n_mapped``,
        ``missed`` (names in view but not mapped), ``duplicates`` (landmarks of a mapped
        object's class within ``match_radius_m`` of it that were not matched),
        ``false_positives`` (other unmatched landmarks), ``n_landmarks``.
    """
    radius = check_positive("match_radius_m", match_radius_m)
    view = {t["name"] for t in truth} if in_view is None else set(in_view)
    pairs = []
    for ti, t in enumerate(truth):
        for li, lm in enumerate(landmarks):
            if lm["class"] != t["class"]:
                continue
            d = math.hypot(lm["x_m"] - t["x_m"], lm["y_m"] - t["y_m"])
            if d <= radius:
                pairs.append((d, ti, li))
    pairs.sort()
    t_match: dict[int, tuple[int, float]] = {}
    l_used: set[int] = set()
    for d, ti, li in pairs:
        if ti in t_match or li in l_used:
            continue
        t_match[ti] = (li, d)
        l_used.add(li)
    objects = []
    for ti, t in enumerate(truth):
        li, d = t_match.get(ti, (-1, float("nan")))
        objects.append(
            {
                "name": t["name"],
                "class": t["class"],
                "x_m": float(t["x_m"]),
                "y_m": float(t["y_m"]),
                "in_view": t["name"] in view,
                "mapped": li >= 0,
                "error_m": float(d),
                "landmark": int(li),
            }
        )
    errs = np.array([o["error_m"] for o in objects if o["mapped"]], dtype=np.float64)
    duplicates, false_pos = [], []
    for li, lm in enumerate(landmarks):
        if li in l_used:
            continue
        near = [
            ti for ti in t_match
            if truth[ti]["class"] == lm["class"]
            and math.hypot(lm["x_m"] - truth[ti]["x_m"], lm["y_m"] - truth[ti]["y_m"]) <= radius
        ]
        (duplicates if near else false_pos).append(int(li))
    return {
        "objects": objects,
        "n_landmarks": len(landmarks),
        "n_mapped": int(errs.size),
        "mean_error_m": float(errs.mean()) if errs.size else float("nan"),
        "max_error_m": float(errs.max()) if errs.size else float("nan"),
        "missed": [o["name"] for o in objects if o["in_view"] and not o["mapped"]],
        "duplicates": duplicates,
        "false_positives": false_pos,
    }
