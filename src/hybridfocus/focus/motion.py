"""Ego-motion in the image: how the scene moves between two frames because the robot moves (L1).

The hybrid focus predicts where the current focus region will be in the next frame. The robot's
own motion moves the whole scene in the image; this module turns it into an
:class:`ImageMotion` (an affine map ``x' = A x + b`` from pixel positions in the earlier frame to
positions in the later frame) from one of three sources:

* **odometry / INS poses** through a camera model: :class:`DownwardCamera` (metres -> pixels via
  the altitude and the focal length; yaw rotates the image) or :class:`ForwardCamera` (yaw ->
  horizontal shift; sideways motion too when the scene depth is known), driven by a
  :class:`PoseTrajectory` (:class:`OdometryMotion`);
* **image shifts** recorded elsewhere: :class:`ShiftTrajectory` (per-row ``dx_px, dy_px``);
* **the images themselves**: :class:`PhaseCorrelationMotion` (phase correlation of consecutive
  frames, numpy FFT, or OpenCV's ``phaseCorrelate`` imported lazily).

All three are stateful stages with the same interface, ``update(stamp_ns, image_bgr=None) ->
ImageMotion`` (the motion since the previous call) and ``reset()``.

Conventions
-----------
Image points are (x, y) pixels, x right, y down. A scene point seen at ``p`` in the earlier frame
is seen at ``A p + b`` in the later one: a camera moving right makes the scene move left, so the
image shift ``dx_px`` is negative. Robot motion follows REP 103 (x forward, y left, yaw
counter-clockwise seen from above).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .._validation import as_array, check_finite, check_in, check_int, check_positive
from ..geometry import focal_px_from_hfov
from ..types import Pose2D

__all__ = [
    "MOTION_SOURCES",
    "ImageMotion",
    "as_image_motion",
    "relative_pose",
    "DownwardCamera",
    "ForwardCamera",
    "PoseTrajectory",
    "ShiftTrajectory",
    "OdometryMotion",
    "PhaseCorrelationMotion",
    "EgoMotionSource",
    "NoMotion",
    "phase_correlate",
]


#: where an :class:`ImageMotion` came from
MOTION_SOURCES = ("odometry", "shift", "visual", "none")


def _wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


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


def relative_pose(start: Pose2D, end: Pose2D) -> Pose2D:
    """The motion from pose ``start`` to pose ``end``, expressed in ``start``'s robot frame.

    Returns
    -------
    Pose2D
        ``x_m`` forward, ``y_m`` left, ``yaw_rad`` the heading change in (-pi, pi].
    """
    dxw = end.x_m - start.x_m
    dyw = end.y_m - start.y_m
    c, s = math.cos(start.yaw_rad), math.sin(start.yaw_rad)
    return Pose2D(c * dxw + s * dyw, -s * dxw + c * dyw, _wrap_angle(end.yaw_rad - start.yaw_rad))


# --------------------------------------------------------------------------- camera models


def _check_wh(image_wh: tuple[int, int]) -> tuple[int, int]:
    if len(image_wh) != 2:
        raise ValueError(f"image_wh must be (width, height), got {image_wh!r}")
    return check_int("image_wh[0] (width)", image_wh[0], minimum=1), check_int("image_wh[1] (height)", image_wh[1], minimum=1)


@dataclass(frozen=True)
class DownwardCamera:
    """A camera looking straight down at flat ground (a survey AUV, a floor-facing robot camera).

    The top of the image points forward (robot +x), the right of the image to the robot's right
    (robot -y). A ground point at robot-frame (X, Y) metres is seen at
    ``x = cx - (Y - my) f / h``, ``y = cy - (X - mx) f / h``: moving forward by d metres moves the
    scene down by ``d f / h`` pixels; turning left rotates the image about the camera's point.

    Parameters
    ----------
    focal_px : float
        Focal length in pixels.
    altitude_m : float
        Height of the camera above the ground, metres.
    image_wh : (int, int)
        Image size; the principal point is its centre.
    mount_xy_m : (float, float)
        Camera position in the robot frame (forward, left), metres; default on the rotation axis.
    """

    focal_px: float
    altitude_m: float
    image_wh: tuple[int, int]
    mount_xy_m: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "focal_px", check_positive("focal_px", self.focal_px))
        object.__setattr__(self, "altitude_m", check_positive("altitude_m", self.altitude_m))
        object.__setattr__(self, "image_wh", _check_wh(self.image_wh))
        if len(self.mount_xy_m) != 2 or not all(math.isfinite(float(v)) for v in self.mount_xy_m):
            raise ValueError(f"mount_xy_m must be two finite numbers (forward, left), got {self.mount_xy_m!r}")

    @classmethod
    def from_fov(cls, hfov_rad: float, altitude_m: float, image_wh: tuple[int, int], **kwargs: Any) -> "DownwardCamera":
        """Build from the horizontal field of view: ``f = (W / 2) / tan(hfov / 2)``."""
        hfov = check_positive("hfov_rad", hfov_rad)
        if hfov >= math.pi:
            raise ValueError(f"hfov_rad must be < pi, got {hfov}")
        w, _ = _check_wh(image_wh)
        return cls(focal_px_from_hfov(math.degrees(hfov), w), altitude_m, image_wh, **kwargs)

    @property
    def metres_per_px(self) -> float:
        """Ground sampling distance ``h / f``."""
        return self.altitude_m / self.focal_px

    def image_motion(self, delta: Pose2D) -> ImageMotion:
        """Image motion for a robot motion ``delta`` (in the earlier robot frame, see :func:`relative_pose`)."""
        k = self.metres_per_px
        cx, cy = self.image_wh[0] / 2.0, self.image_wh[1] / 2.0
        mx, my = (float(v) for v in self.mount_xy_m)
        # image (x, y, 1) -> robot ground (X, Y, 1)
        to_robot = np.array([[0.0, -k, mx + k * cy], [-k, 0.0, my + k * cx], [0.0, 0.0, 1.0]])
        to_image = np.linalg.inv(to_robot)
        c, s = math.cos(delta.yaw_rad), math.sin(delta.yaw_rad)
        # P_later = R(-yaw) (P_earlier - d)
        rt = np.array([[c, s], [-s, c]])
        move = np.eye(3)
        move[:2, :2] = rt
        move[:2, 2] = -rt @ np.array([delta.x_m, delta.y_m])
        return ImageMotion((to_image @ move @ to_robot)[:2], "odometry", 1.0)


@dataclass(frozen=True)
class ForwardCamera:
    """A camera looking forward along the robot's heading (a TurtleBot's camera).

    A heading change moves the scene horizontally by ``f tan(dyaw)`` pixels (turning left moves
    the scene right); the model is a pure translation, exact at the image centre. Forward motion
    changes the scale by an amount that depends on the unknown depth and is ignored; sideways
    motion moves the scene by ``f dy / depth_m`` when ``depth_m`` is given.

    Parameters
    ----------
    focal_px : float
        Focal length in pixels.
    image_wh : (int, int)
        Image size.
    depth_m : float, optional
        Typical distance of the scene, metres, for the sideways term; ``None`` ignores translation.
    """

    focal_px: float
    image_wh: tuple[int, int]
    depth_m: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "focal_px", check_positive("focal_px", self.focal_px))
        object.__setattr__(self, "image_wh", _check_wh(self.image_wh))
        if self.depth_m is not None:
            object.__setattr__(self, "depth_m", check_positive("depth_m", self.depth_m))

    @classmethod
    def from_fov(cls, hfov_rad: float, image_wh: tuple[int, int], **kwargs: Any) -> "ForwardCamera":
        """Build from the horizontal field of view (e.g. ``math.radians(62.2)`` for a Raspberry Pi camera v2)."""
        hfov = check_positive("hfov_rad", hfov_rad)
        if hfov >= math.pi:
            raise ValueError(f"hfov_rad must be < pi, got {hfov}")
        w, _ = _check_wh(image_wh)
        return cls(focal_px_from_hfov(math.degrees(hfov), w), image_wh, **kwargs)

    def image_motion(self, delta: Pose2D) -> ImageMotion:
        """Image motion for a robot motion ``delta`` (in the earlier robot frame)."""
        yaw = delta.yaw_rad
        if abs(yaw) >= math.pi / 2:
            raise ValueError(f"a heading change of {math.degrees(yaw):.1f} deg between two frames is too large for a forward camera")
        dx = self.focal_px * math.tan(yaw)
        if self.depth_m is not None:
            dx += self.focal_px * delta.y_m / self.depth_m
        return ImageMotion.translation(dx, 0.0, source="odometry")


# --------------------------------------------------------------------------- trajectories


def _check_times(name: str, t_s: np.ndarray) -> np.ndarray:
    t = as_array(name, t_s, dtype=np.float64, ndim=1)
    if t.size < 2:
        raise ValueError(f"{name} needs at least two samples to interpolate motion, got {t.size}")
    check_finite(name, t)
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(f"{name} must increase strictly: sample {i} ({t[i]:.6f} s) is not after sample {i - 1} ({t[i - 1]:.6f} s)")
    return t


class _Timeline:
    t_s: np.ndarray
    name: str

    def _check_range(self, t: float) -> None:
        lo, hi = float(self.t_s[0]), float(self.t_s[-1])
        tol = 1e-6 + 1e-9 * max(abs(lo), abs(hi))
        if not (lo - tol <= t <= hi + tol):
            raise ValueError(
                f"{self.name} covers t = {lo:.3f} .. {hi:.3f} s, but motion at t = {t:.3f} s was asked for; "
                "record motion for the whole input (times in the frames' clock, seconds), or shorten the input"
            )


class PoseTrajectory(_Timeline):
    """Robot poses over time (odometry or INS), linearly interpolated (yaw unwrapped).

    Parameters
    ----------
    t_s : array_like, shape (n,), float64
        Times, seconds, strictly increasing, n >= 2; in the clock of the frame stamps.
    x_m, y_m, yaw_rad : array_like, shape (n,), float64
        Poses in the map frame.
    name : str
        Used in error messages (e.g. the file it came from).
    """

    def __init__(self, t_s: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, yaw_rad: np.ndarray, name: str = "pose trajectory") -> None:
        self.name = name
        self.t_s = _check_times("t_s", t_s)
        n = self.t_s.size
        self.x_m = check_finite("x_m", as_array("x_m", x_m, dtype=np.float64, shape=(n,)))
        self.y_m = check_finite("y_m", as_array("y_m", y_m, dtype=np.float64, shape=(n,)))
        self.yaw_rad = check_finite("yaw_rad", as_array("yaw_rad", yaw_rad, dtype=np.float64, shape=(n,)))
        self._yaw_unwrapped = np.unwrap(self.yaw_rad)

    def __len__(self) -> int:
        return int(self.t_s.size)

    def pose_at(self, t_s: float) -> Pose2D:
        """Interpolated pose at time ``t_s`` (seconds); outside the recorded span raises ``ValueError``."""
        t = float(t_s)
        self._check_range(t)
        t = min(max(t, float(self.t_s[0])), float(self.t_s[-1]))
        return Pose2D(
            float(np.interp(t, self.t_s, self.x_m)),
            float(np.interp(t, self.t_s, self.y_m)),
            float(np.interp(t, self.t_s, self._yaw_unwrapped)),
        )

    def delta(self, t0_s: float, t1_s: float) -> Pose2D:
        """Robot motion from ``t0_s`` to ``t1_s`` in the robot frame at ``t0_s``."""
        return relative_pose(self.pose_at(t0_s), self.pose_at(t1_s))

    def __repr__(self) -> str:
        return f"PoseTrajectory({len(self)} poses, t = {self.t_s[0]:.3f} .. {self.t_s[-1]:.3f} s)"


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


class OdometryMotion:
    """Image motion from robot poses through a camera model.

    Parameters
    ----------
    trajectory : PoseTrajectory
        Robot poses over time, in the clock of the frame stamps.
    camera : DownwardCamera or ForwardCamera
        Anything with ``image_motion(delta: Pose2D) -> ImageMotion``.
    """

    def __init__(self, trajectory: PoseTrajectory, camera: DownwardCamera | ForwardCamera) -> None:
        if not isinstance(trajectory, PoseTrajectory):
            raise TypeError(f"trajectory must be a PoseTrajectory, got {type(trajectory).__name__}")
        if not callable(getattr(camera, "image_motion", None)):
            raise TypeError(f"camera must have image_motion(delta), e.g. DownwardCamera or ForwardCamera, got {type(camera).__name__}")
        self.trajectory = trajectory
        self.camera = camera
        self._last_ns: int | None = None

    def between(self, t0_s: float, t1_s: float) -> ImageMotion:
        """Image motion from ``t0_s`` to ``t1_s`` (seconds)."""
        return self.camera.image_motion(self.trajectory.delta(t0_s, t1_s))

    def update(self, stamp_ns: int, image_bgr: np.ndarray | None = None) -> ImageMotion:
        """Motion since the previous call's stamp (identity on the first call)."""
        stamp_ns = check_int("stamp_ns", stamp_ns)
        prev, self._last_ns = self._last_ns, stamp_ns
        if prev is None:
            self.trajectory.pose_at(stamp_ns * 1e-9)  # range check
            return ImageMotion.identity("odometry")
        return self.between(prev * 1e-9, stamp_ns * 1e-9)

    def reset(self) -> "OdometryMotion":
        self._last_ns = None
        return self

    def __repr__(self) -> str:
        return f"OdometryMotion({self.trajectory!r}, {self.camera!r})"


# The visual estimate lives in its own module; it is part of this module's interface.
from .visual_motion import PhaseCorrelationMotion, phase_correlate  # noqa: E402

