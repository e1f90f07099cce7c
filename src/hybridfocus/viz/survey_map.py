"""The survey's trajectory over the terrain map (L3 drawing, OpenCV)."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

__all__ = ["draw_survey_map", "TERRAIN_COLOURS_BGR"]

#: display colour per terrain class (sand, rock, weed, gravel)
TERRAIN_COLOURS_BGR = ((150, 205, 230), (105, 100, 100), (80, 150, 80), (150, 160, 165))


def draw_survey_map(terrain: np.ndarray, class_res_m: float, path_xy_m: np.ndarray, objects: Sequence[Any],
                    duration_s: float, *, coverage: np.ndarray | None = None, coverage_res_m: float = 0.1,
                    visits: Sequence[dict] = (), px_per_m: float = 20.0, title: str = "") -> np.ndarray:
    """North-up BGR image: terrain classes, the area seen (lighter), the vehicle's path (blue,
    start circle), the novel objects (static: filled markers; moving: their track over the run,
    arrow at the end), the curious policy's visits (yellow rings).

    Parameters
    ----------
    terrain : ndarray, shape (rows, cols), int
        Class per cell, row 0 at y = 0.
    class_res_m : float
    path_xy_m : ndarray, shape (n, 2)
    objects : sequence of NovelObject
    duration_s : float
        Objects' tracks are drawn over [0, duration_s].
    coverage : ndarray, shape (r, c), optional
        1 where the seabed was seen (row 0 at y = 0), ``coverage_res_m`` cells.
    visits : sequence of dict
        ``{"x_m", "y_m", ...}`` per target visited.
    """
    import cv2

    H_m, W_m = terrain.shape[0] * class_res_m, terrain.shape[1] * class_res_m
    w, h = int(round(W_m * px_per_m)), int(round(H_m * px_per_m))
    pal = np.asarray(TERRAIN_COLOURS_BGR, np.uint8)
    img = cv2.resize(pal[np.clip(terrain, 0, len(pal) - 1)], (w, h), interpolation=cv2.INTER_NEAREST).astype(np.float32)
    if coverage is not None:
        seen = cv2.resize(coverage.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST).astype(bool)
        img[~seen] *= 0.55  # what was never in view is darker
    img = np.ascontiguousarray(img[::-1].astype(np.uint8))

    def px(xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return np.stack([xy[:, 0] * px_per_m, (H_m - xy[:, 1]) * px_per_m], axis=1).round().astype(np.int32)

    for o in objects:
        if o.velocity_m_s == (0.0, 0.0):
            p = px(np.array(o.start_xy_m))[0]
            cv2.drawMarker(img, tuple(int(v) for v in p), tuple(int(v) for v in o.colour_bgr), cv2.MARKER_STAR, 14, 2)
        else:
            ts = np.linspace(max(0.0, o.start_s), min(duration_s, o.end_s), 50)
            pts = [o.position(t) for t in ts]
            pts = np.array([q for q in pts if q is not None])
            if len(pts) > 1:
                cv2.polylines(img, [px(pts).reshape(-1, 1, 2)], False, (40, 40, 210), 1, cv2.LINE_AA)
                cv2.circle(img, tuple(int(v) for v in px(pts[-1])[0]), 3, (40, 40, 210), -1, cv2.LINE_AA)
    path = np.asarray(path_xy_m, dtype=np.float64).reshape(-1, 2)
    if len(path) > 1:
        cv2.polylines(img, [px(path).reshape(-1, 1, 2)], False, (200, 90, 20), 2, cv2.LINE_AA)
        cv2.circle(img, tuple(int(v) for v in px(path[0])[0]), 5, (200, 90, 20), 2, cv2.LINE_AA)
    for v in visits:
        cv2.circle(img, tuple(int(q) for q in px(np.array([v["x_m"], v["y_m"]]))[0]), 9, (0, 230, 255), 2, cv2.LINE_AA)
    if title:
        cv2.putText(img, title, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img
