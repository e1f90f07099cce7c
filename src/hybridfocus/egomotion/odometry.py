"""Ego-motion from odometry / INS poses through a camera model (L1).

Robot poses over time (:class:`PoseTrajectory`, linearly interpolated) give the robot's motion
between two frames (:func:`relative_pose`); a camera model turns it into an
:class:`~hybridfocus.egomotion.image_motion.ImageMotion`: :class:`DownwardCamera` (metres ->
pixels via the altitude and the focal length; yaw rotates the image) or :class:`ForwardCamera`
(yaw -> horizontal shift; sideways motion too when the scene depth is known).
:class:`OdometryMotion` is the stateful stage that combines the two.

Conventions
-----------
Image points are (x, y) pixels, x right, y down (see :mod:`hybridfocus.egomotion.image_motion`).
Robot motion follows REP 103 (x forward, y left, yaw counter-clockwise seen from above).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_array, check_finite, check_int, check_positive
from ..geometry import PinholeCamera, focal_px_from_hfov
from ..types import Pose2D
from ._timeline import _check_times, _Timeline
from .image_motion import ImageMotion

__all__ = [
    "relative_pose",
    "DownwardCamera",
    "ForwardCamera",
    "PoseTrajectory",
    "OdometryMotion",
]


def _wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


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

    @classmethod
    def from_pinhole(cls, camera: PinholeCamera, altitude_m: float, **kwargs: Any) -> "DownwardCamera":
        """Build from a :class:`~hybridfocus.geometry.PinholeCamera` (square pixels, centred principal point)."""
        return cls(camera.focal_px, altitude_m, camera.image_wh, **kwargs)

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

    @classmethod
    def from_pinhole(cls, camera: PinholeCamera, **kwargs: Any) -> "ForwardCamera":
        """Build from a :class:`~hybridfocus.geometry.PinholeCamera` (square pixels, centred principal point)."""
        return cls(camera.focal_px, camera.image_wh, **kwargs)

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


# --------------------------------------------------------------------------- ego-motion source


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

