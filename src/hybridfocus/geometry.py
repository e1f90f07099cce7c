"""The image-plane geometry every layer shares (L0): the cell grid and the pinhole camera.

Conventions (``docs/conventions.md``): pixel (x, y) with x to the right and y down, pixel
centres at ``i + 0.5``; a cell of edge ``s`` px covers ``[c s, (c + 1) s) x [r s, (r + 1) s)``
for (row r, column c); the last row and column may be cut by the image border. Positions are
float64 ``(x, y)`` pairs, cells int ``(row, col)`` pairs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._validation import check_int, check_nonneg, check_positive

__all__ = ["grid_shape", "cell_areas_px", "cell_centres_xy_px", "cells_box_xyxy_px", "cells_of_points",
           "focal_px_from_hfov", "PinholeCamera"]


def grid_shape(image_wh: tuple[int, int], cell_px: int) -> tuple[int, int]:
    """(rows, cols) of the cells covering a W x H image (a cut last row/column counts)."""
    w, h = int(image_wh[0]), int(image_wh[1])
    s = int(cell_px)
    return -(-h // s), -(-w // s)


def cell_areas_px(shape: tuple[int, int], cell_px: int, image_wh: tuple[int, int] | None = None) -> np.ndarray:
    """Pixels of each cell inside the image, shape (rows, cols), float64 (``s²`` without ``image_wh``)."""
    rows, cols = shape
    s = float(cell_px)
    if image_wh is None:
        return np.full((rows, cols), s * s)
    w, h = image_wh
    cw = np.clip(w - np.arange(cols) * s, 0.0, s)
    rh = np.clip(h - np.arange(rows) * s, 0.0, s)
    return rh[:, None] * cw[None, :]


def cell_centres_xy_px(rows: np.ndarray | int, cols: np.ndarray | int, cell_px: int,
                       image_wh: tuple[int, int] | None = None) -> np.ndarray:
    """Centres (x, y) of cells (rows, cols), shape (..., 2), float64: of the whole cell, or, with
    ``image_wh``, of its part inside the image."""
    s = float(cell_px)
    x0 = np.asarray(cols, dtype=np.float64) * s
    y0 = np.asarray(rows, dtype=np.float64) * s
    x1, y1 = x0 + s, y0 + s
    if image_wh is not None:
        x1 = np.minimum(x1, image_wh[0])
        y1 = np.minimum(y1, image_wh[1])
    return np.stack([(x0 + x1) / 2, (y0 + y1) / 2], axis=-1)


def cells_box_xyxy_px(cells: np.ndarray, cell_px: int, image_wh: tuple[int, int] | None = None) -> np.ndarray:
    """Bounding box (x0, y0, x1, y1) of cells, shape (m, 2) (row, col), m >= 1, clipped to the image; float64."""
    c = np.asarray(cells).reshape(-1, 2)
    r0, c0 = c.min(axis=0)
    r1, c1 = c.max(axis=0) + 1
    s = cell_px
    box = np.array([c0 * s, r0 * s, c1 * s, r1 * s], dtype=np.float64)
    if image_wh is not None:
        box[[0, 2]] = np.clip(box[[0, 2]], 0, image_wh[0])
        box[[1, 3]] = np.clip(box[[1, 3]], 0, image_wh[1])
    return box


def cells_of_points(points_xy: np.ndarray, cell_px: int, shape: tuple[int, int] | None = None) -> np.ndarray:
    """The distinct cells (row, col) holding points (x, y), shape (n, 2) -> (m, 2) int32, sorted;
    with ``shape``, only cells inside the grid."""
    p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    if not p.size:
        return np.zeros((0, 2), np.int32)
    rc = np.floor(p[:, ::-1] / cell_px).astype(np.int64)
    if shape is not None and tuple(shape) != (0, 0):
        ok = (rc[:, 0] >= 0) & (rc[:, 0] < shape[0]) & (rc[:, 1] >= 0) & (rc[:, 1] < shape[1])
        rc = rc[ok]
    return np.unique(rc, axis=0).astype(np.int32).reshape(-1, 2)


def focal_px_from_hfov(hfov_deg: float, width_px: int) -> float:
    """Pinhole focal length of a W px wide image with horizontal field of view ``hfov_deg``:
    ``f = (W / 2) / tan(hfov / 2)``."""
    a = float(hfov_deg)
    if not (math.isfinite(a) and 0.0 < a < 180.0):
        raise ValueError(f"hfov_deg must be in (0, 180) for a pinhole camera, got {hfov_deg}")
    if int(width_px) < 1:
        raise ValueError(f"width_px must be >= 1, got {width_px}")
    return (int(width_px) / 2.0) / math.tan(math.radians(a) / 2.0)


@dataclass(frozen=True)
class PinholeCamera:
    """Pinhole intrinsics of a camera (pixels; principal point in continuous pixel coordinates).

    Attributes
    ----------
    width_px, height_px : int
        Image size.
    fx_px, fy_px : float
        Focal lengths in pixels.
    cx_px, cy_px : float
        Principal point; ``width_px / 2`` is the centre line of the image (pixel centres
        sit at ``c + 0.5``, see ``docs/conventions.md``).
    """

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "width_px", check_int("width_px", self.width_px, minimum=1))
        object.__setattr__(self, "height_px", check_int("height_px", self.height_px, minimum=1))
        for name in ("fx_px", "fy_px"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("cx_px", "cy_px"):
            object.__setattr__(self, name, check_nonneg(name, getattr(self, name)))

    @classmethod
    def from_hfov(cls, hfov_deg: float, width_px: int, height_px: int) -> "PinholeCamera":
        """Square-pixel pinhole camera with the given horizontal field of view, centred principal point."""
        hfov = check_positive("hfov_deg", hfov_deg)
        if hfov >= 180:
            raise ValueError(f"hfov_deg must be < 180 for a pinhole camera, got {hfov}")
        w = check_int("width_px", width_px, minimum=1)
        h = check_int("height_px", height_px, minimum=1)
        f = focal_px_from_hfov(hfov, w)
        return cls(w, h, f, f, w / 2.0, h / 2.0)

    @classmethod
    def from_focal_or_hfov(cls, image_wh: tuple[int, int], focal_px: float | None = None,
                           hfov_deg: float | None = None) -> "PinholeCamera":
        """Square pixels, centred principal point, from the focal length in pixels or the
        horizontal field of view (exactly one of them)."""
        if (focal_px is None) == (hfov_deg is None):
            raise ValueError(f"give the camera's focal_px or its hfov_deg (one of them), got focal_px={focal_px}, hfov_deg={hfov_deg}")
        w = check_int("width_px", image_wh[0], minimum=1)
        h = check_int("height_px", image_wh[1], minimum=1)
        if hfov_deg is not None:
            return cls.from_hfov(hfov_deg, w, h)
        return cls(w, h, focal_px, focal_px, w / 2.0, h / 2.0)

    @property
    def image_wh(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.width_px, self.height_px

    @property
    def focal_px(self) -> float:
        """The horizontal focal length (the one focal length of square pixels)."""
        return self.fx_px

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view in degrees (symmetric about the principal point only if centred)."""
        return math.degrees(math.atan(self.cx_px / self.fx_px) + math.atan((self.width_px - self.cx_px) / self.fx_px))
