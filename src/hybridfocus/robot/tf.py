"""Static sensor transforms (a TF tree's fixed part) -> the camera and LiDAR mount (L1).

ROS publishes where a robot's sensors sit as ``/tf_static`` transforms parent -> child
(translation, quaternion). :class:`StaticTransforms` collects them and gives the planar pose of
a sensor frame in the robot base frame (:meth:`~StaticTransforms.mount`). A camera frame named
``*_optical_frame`` looks along its z axis (REP 103: z forward, x right, y down); any other
frame along its x axis. Heights are dropped: the map is planar.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..mapping.geometry import SensorMount
from ..types import Pose2D

__all__ = ["StaticTransforms", "rotation_from_quaternion"]


def rotation_from_quaternion(x: float, y: float, z: float, w: float) -> np.ndarray:
    """3 x 3 rotation matrix of a quaternion (normalised here)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or n == 0.0:
        raise ValueError(f"a rotation quaternion must be finite and non-zero, got ({x}, {y}, {z}, {w})")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _name(frame: str) -> str:
    return frame.lstrip("/")


class StaticTransforms:
    """A set of fixed transforms parent -> child (the last one given for a child wins)."""

    def __init__(self) -> None:
        self.edges: dict[str, tuple[str, np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.edges)

    def add(self, parent: str, child: str, translation_m: tuple[float, float, float],
            quaternion_xyzw: tuple[float, float, float, float]) -> None:
        """The pose of frame ``child`` in frame ``parent``."""
        t = np.asarray(translation_m, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(t)):
            raise ValueError(f"transform {parent} -> {child}: translation must be finite, got {t}")
        self.edges[_name(child)] = (_name(parent), rotation_from_quaternion(*quaternion_xyzw), t)

    def add_message(self, msg: Any) -> int:
        """Every transform of a ``tf2_msgs/TFMessage`` (ROS 1 or 2, or a deserialised log message);
        returns how many were added."""
        n = 0
        for tr in msg.transforms:
            v, q = tr.transform.translation, tr.transform.rotation
            self.add(tr.header.frame_id, tr.child_frame_id, (v.x, v.y, v.z), (q.x, q.y, q.z, q.w))
            n += 1
        return n

    def chain(self, base: str, frame: str) -> tuple[np.ndarray, np.ndarray] | None:
        """Rotation and translation of ``frame`` in ``base``, or None when no chain of transforms joins them."""
        R, t = np.eye(3), np.zeros(3)
        f, base = _name(frame), _name(base)
        for _ in range(64):
            if f == base:
                return R, t
            if f not in self.edges:
                return None
            parent, Rp, tp = self.edges[f]
            R, t = Rp @ R, Rp @ t + tp
            f = parent
        return None

    def planar_pose(self, base: str, frame: str) -> Pose2D | None:
        """The sensor frame's planar pose in ``base``: position, and the heading of the axis it
        looks along (z for ``*_optical_frame``, else x)."""
        c = self.chain(base, frame)
        if c is None:
            return None
        R, t = c
        axis = R[:, 2] if _name(frame).endswith("optical_frame") else R[:, 0]
        return Pose2D(float(t[0]), float(t[1]), math.atan2(axis[1], axis[0]))

    def mount(self, base: str, scan_frame: str | None, camera_frame: str | None,
              default: SensorMount | None = None) -> tuple[SensorMount, dict[str, Any]]:
        """The :class:`SensorMount` from these transforms, each sensor falling back on ``default``'s
        (both at the base origin without one); ``info`` says what was found."""
        default = default or SensorMount()
        info: dict[str, Any] = {"base_frame": base, "scan_frame": scan_frame or None, "camera_frame": camera_frame or None}
        lidar = self.planar_pose(base, scan_frame) if scan_frame else None
        camera = self.planar_pose(base, camera_frame) if camera_frame else None
        info["lidar_from"] = "tf" if lidar is not None else "options"
        info["camera_from"] = "tf" if camera is not None else "options"
        lidar, camera = lidar or default.lidar, camera or default.camera
        info["lidar_pose"] = [lidar.x_m, lidar.y_m, lidar.yaw_rad]
        info["camera_pose"] = [camera.x_m, camera.y_m, camera.yaw_rad]
        return SensorMount(camera=camera, lidar=lidar), info
