"""Image motion, the ego-motion interface and the sources that need no camera model (L1).

The robot's own motion moves the whole scene in the image. :class:`ImageMotion` is that motion
between two frames: an affine map ``x' = A x + b`` from pixel positions in the earlier frame to
positions in the later frame. Every ego-motion source is a stateful stage with the interface
:class:`EgoMotionSource`, ``update(stamp_ns, image_bgr=None) -> ImageMotion`` (the motion since the
previous call) and ``reset()``. This module holds the sources that need neither a camera model nor
the images: :class:`NoMotion` (a still camera) and :class:`ShiftTrajectory` (image shifts recorded
elsewhere, per-row ``dx_px, dy_px``).

Conventions
-----------
Image points are (x, y) pixels, x right, y down. A scene point seen at ``p`` in the earlier frame
is seen at ``A p + b`` in the later one: a camera moving right makes the scene move left, so the
image shift ``dx_px`` is negative.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .._validation import as_array, check_finite, check_in, check_int
from ._timeline import _check_times, _Timeline

__all__ = [
    "MOTION_SOURCES",
    "ImageMotion",
    "as_image_motion",
    "EgoMotionSource",
    "NoMotion",
    "ShiftTrajectory",
]


#: where an :class:`ImageMotion` came from
MOTION_SOURCES = ("odometry", "shift", "visual", "none")


# --------------------------------------------------------------------------- ImageMotion


@dataclass(frozen=True, eq=False)
class ImageMotion:
    """Apparent motion of the scene between two frames: ``x_later = A x_earlier + b``.

    Attributes
    ----------
    matrix : ndarray, shape (2, 3), float64
        ``[A | b]``; the identity ``[[1, 0, 0], [0, 1, 0]]`` means no motion.
    source : str
        One of :data:`MOTION_SOURCES`.
    confidence : float
        In [0, 1]: 1 for odometry and recorded shifts, the correlation peak for visual estimates,
        0 for ``source="none"``.
    """

    matrix: np.ndarray = field(default_factory=lambda: np.eye(2, 3))
    source: str = "none"
    confidence: float = 0.0

    def __post_init__(self) -> None:
        m = as_array("matrix", self.matrix, dtype=np.float64, shape=(2, 3))
        check_finite("matrix", m)
        object.__setattr__(self, "matrix", m)
        check_in("source", self.source, MOTION_SOURCES)
        c = float(self.confidence)
        if not 0.0 <= c <= 1.0:
            raise ValueError(f"confidence must be in [0, 1], got {c}")
        object.__setattr__(self, "confidence", c)

    @classmethod
    def identity(cls, source: str = "none", confidence: float | None = None) -> "ImageMotion":
        """No motion (``source="none"`` by default, with confidence 0)."""
        conf = (0.0 if source == "none" else 1.0) if confidence is None else confidence
        return cls(np.eye(2, 3), source, conf)

    @classmethod
    def translation(cls, dx_px: float, dy_px: float, source: str = "shift", confidence: float = 1.0) -> "ImageMotion":
        """A pure image shift: the scene moves by (dx_px, dy_px)."""
        m = np.eye(2, 3)
        m[0, 2] = float(dx_px)
        m[1, 2] = float(dy_px)
        return cls(m, source, confidence)

    @property
    def shift_px(self) -> np.ndarray:
        """The translation part ``b``, shape (2,), float64 (the shift of the image origin)."""
        return self.matrix[:, 2].copy()

    def shift_at(self, xy_px: np.ndarray | tuple[float, float]) -> np.ndarray:
        """How far the point ``xy_px`` moves, shape (2,), float64."""
        p = np.asarray(xy_px, dtype=np.float64).reshape(2)
        return self.apply(p) - p

    @property
    def is_identity(self) -> bool:
        return bool(np.allclose(self.matrix, np.eye(2, 3), rtol=0.0, atol=1e-12))

    def apply(self, xy_px: np.ndarray) -> np.ndarray:
        """Map points, shape (..., 2), from the earlier frame to the later one (float64)."""
        p = np.asarray(xy_px, dtype=np.float64)
        if p.shape[-1:] != (2,):
            raise ValueError(f"points must have shape (..., 2), got {p.shape}")
        return p @ self.matrix[:, :2].T + self.matrix[:, 2]

    def apply_box(self, box_xyxy_px: np.ndarray) -> np.ndarray:
        """Map a box (4,) or boxes (n, 4) and return the axis-aligned bounding box(es) of the result."""
        b = np.asarray(box_xyxy_px, dtype=np.float64)
        single = b.ndim == 1
        b = b.reshape(-1, 4)
        corners = np.stack([b[:, [0, 1]], b[:, [2, 1]], b[:, [0, 3]], b[:, [2, 3]]], axis=1)  # (n, 4, 2)
        moved = self.apply(corners)
        out = np.concatenate([moved.min(axis=1), moved.max(axis=1)], axis=1)
        return out[0] if single else out

    def then(self, later: "ImageMotion") -> "ImageMotion":
        """This motion followed by ``later`` (earliest frame -> latest frame)."""
        a = np.vstack([self.matrix, [0.0, 0.0, 1.0]])
        b = np.vstack([later.matrix, [0.0, 0.0, 1.0]])
        src = self.source if self.source == later.source else ("none" if "none" in (self.source, later.source) else self.source)
        return ImageMotion((b @ a)[:2], src, min(self.confidence, later.confidence))

    def inverse(self) -> "ImageMotion":
        """The motion from the later frame back to the earlier one."""
        a = np.vstack([self.matrix, [0.0, 0.0, 1.0]])
        return ImageMotion(np.linalg.inv(a)[:2], self.source, self.confidence)

    def __repr__(self) -> str:
        dx, dy = self.matrix[:, 2]
        return f"ImageMotion(shift=({dx:.2f}, {dy:.2f}) px, source={self.source!r}, confidence={self.confidence:.2f})"


def as_image_motion(motion: Any, name: str = "ego_motion") -> ImageMotion:
    """Accept an :class:`ImageMotion`, ``None`` (no motion), a shift ``(dx_px, dy_px)`` or a (2, 3) matrix.

    Raises
    ------
    TypeError, ValueError
        For anything else, naming ``name``.
    """
    if motion is None:
        return ImageMotion.identity()
    if isinstance(motion, ImageMotion):
        return motion
    try:
        arr = np.asarray(motion, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an ImageMotion, a shift (dx_px, dy_px), a 2x3 matrix or None, got {motion!r}") from exc
    if arr.shape == (2,):
        check_finite(name, arr)
        return ImageMotion.translation(arr[0], arr[1])
    if arr.shape == (2, 3):
        return ImageMotion(arr, "shift", 1.0)
    raise ValueError(f"{name} must be a shift (dx_px, dy_px) or a 2x3 matrix, got shape {arr.shape}")


# --------------------------------------------------------------------------- ego-motion sources


@runtime_checkable
class EgoMotionSource(Protocol):
    """A stateful stage giving the image motion since its previous call."""

    def update(self, stamp_ns: int, image_bgr: np.ndarray | None = None) -> ImageMotion: ...

    def reset(self) -> Any: ...


class NoMotion:
    """An ego-motion source for a still camera: always the identity."""

    def update(self, stamp_ns: int, image_bgr: np.ndarray | None = None) -> ImageMotion:
        return ImageMotion.identity()

    def reset(self) -> "NoMotion":
        return self

    def __repr__(self) -> str:
        return "NoMotion()"


# --------------------------------------------------------------------------- recorded shifts


class ShiftTrajectory(_Timeline):
    """Recorded image shifts: row i gives the scene's shift from time ``t_s[i-1]`` to ``t_s[i]``.

    The shifts are summed into a cumulative image offset, linearly interpolated, so the motion
    between any two times inside the span is available; the first row's shift is ignored (there is
    no earlier row).

    Parameters
    ----------
    t_s : array_like, shape (n,), float64
        Times, seconds, strictly increasing, n >= 2.
    dx_px, dy_px : array_like, shape (n,), float64
        Shift of the scene in the image since the previous row, pixels.
    name : str
        Used in error messages.
    """

    def __init__(self, t_s: np.ndarray, dx_px: np.ndarray, dy_px: np.ndarray, name: str = "shift trajectory") -> None:
        self.name = name
        self.t_s = _check_times("t_s", t_s)
        n = self.t_s.size
        self.dx_px = check_finite("dx_px", as_array("dx_px", dx_px, dtype=np.float64, shape=(n,)))
        self.dy_px = check_finite("dy_px", as_array("dy_px", dy_px, dtype=np.float64, shape=(n,)))
        self._cx = np.concatenate([[0.0], np.cumsum(self.dx_px[1:])])
        self._cy = np.concatenate([[0.0], np.cumsum(self.dy_px[1:])])
        self._last_ns: int | None = None

    def __len__(self) -> int:
        return int(self.t_s.size)

    def offset_at(self, t_s: float) -> np.ndarray:
        """Cumulative scene offset (x, y) px at time ``t_s`` since the first row, shape (2,)."""
        t = float(t_s)
        self._check_range(t)
        return np.array([np.interp(t, self.t_s, self._cx), np.interp(t, self.t_s, self._cy)])

    def between(self, t0_s: float, t1_s: float) -> ImageMotion:
        """Image motion from ``t0_s`` to ``t1_s``."""
        d = self.offset_at(t1_s) - self.offset_at(t0_s)
        return ImageMotion.translation(d[0], d[1], source="shift")

    def update(self, stamp_ns: int, image_bgr: np.ndarray | None = None) -> ImageMotion:
        """Motion since the previous call's stamp (identity on the first call)."""
        stamp_ns = check_int("stamp_ns", stamp_ns)
        prev, self._last_ns = self._last_ns, stamp_ns
        if prev is None:
            self.offset_at(stamp_ns * 1e-9)  # range check
            return ImageMotion.identity("shift")
        return self.between(prev * 1e-9, stamp_ns * 1e-9)

    def reset(self) -> "ShiftTrajectory":
        self._last_ns = None
        return self

    def __repr__(self) -> str:
        return f"ShiftTrajectory({len(self)} shifts, t = {self.t_s[0]:.3f} .. {self.t_s[-1]:.3f} s)"
