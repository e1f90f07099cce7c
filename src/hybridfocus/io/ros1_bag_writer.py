"""Write a robot run as a ROS 1 bag: camera images, LaserScan, Odometry, TF (L3, ``rosbags``).

What ``hybridfocus sim turtlebot --bag FILE`` records, so that a simulated run can be replayed
like a real recording (``hybridfocus run FILE --scan /scan --odom /odom``) or played into the
live node with ``rosbag play``. Messages use the ROS 1 Noetic definitions; ``tf2_msgs/TFMessage``
is registered from its definition. The bag is written to a temporary name and renamed when
closed, so an interrupted run leaves no half-written bag under the final name.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..types import LaserScan2D, Pose2D

__all__ = ["Ros1BagWriter"]

_TF_MSG = "geometry_msgs/TransformStamped[] transforms\n"


class Ros1BagWriter:
    """A ROS 1 bag being written (use as a context manager, or call :meth:`close`).

    Parameters
    ----------
    path : str or Path
        The ``.bag`` file (replaced when the writer closes).
    """

    def __init__(self, path: str | os.PathLike) -> None:
        try:
            from rosbags.rosbag1 import Writer
            from rosbags.typesys import Stores, get_types_from_msg, get_typestore
        except ImportError as exc:
            raise ImportError("writing ROS bags needs rosbags: pip install 'hybridfocus[bags]'") from exc
        self.path = Path(path)
        if self.path.suffix.lower() != ".bag":
            raise ValueError(f"a ROS 1 bag file name ends in .bag, got {str(path)!r}")
        self._tmp = self.path.with_name(self.path.name + ".part")
        self.path.parent.mkdir(parents=True, exist_ok=True)  # as every other writer does
        self._tmp.unlink(missing_ok=True)
        self.ts = get_typestore(Stores.ROS1_NOETIC)
        if "tf2_msgs/msg/TFMessage" not in self.ts.types:
            self.ts.register(get_types_from_msg(_TF_MSG, "tf2_msgs/msg/TFMessage"))
        self._w = Writer(self._tmp)
        self._w.open()
        self._conns: dict[str, Any] = {}
        self._seq: dict[str, int] = {}

    # ---- plumbing
    def _conn(self, topic: str, msgtype: str, latching: bool = False) -> Any:
        if topic not in self._conns:
            self._conns[topic] = self._w.add_connection(topic, msgtype, typestore=self.ts, latching=1 if latching else None)
        return self._conns[topic]

    def _header(self, topic: str, stamp_ns: int, frame_id: str) -> Any:
        T = self.ts.types
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        return T["std_msgs/msg/Header"](seq=seq, stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame_id)

    def _write(self, topic: str, msgtype: str, stamp_ns: int, msg: Any, latching: bool = False) -> None:
        self._w.write(self._conn(topic, msgtype, latching), int(stamp_ns), self.ts.serialize_ros1(msg, msgtype))

    def _quat(self, roll: float, pitch: float, yaw: float) -> Any:
        cr, sr = math.cos(roll / 2), math.sin(roll / 2)
        cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
        cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
        return self.ts.types["geometry_msgs/msg/Quaternion"](
            x=sr * cp * cy - cr * sp * sy, y=cr * sp * cy + sr * cp * sy, z=cr * cp * sy - sr * sp * cy, w=cr * cp * cy + sr * sp * sy)

    # ---- messages
    def image(self, topic: str, stamp_ns: int, frame_id: str, image_bgr: np.ndarray) -> None:
        """A ``sensor_msgs/Image`` (bgr8)."""
        img = np.ascontiguousarray(image_bgr, dtype=np.uint8)
        if img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"image_bgr must be H x W x 3 uint8, got shape {img.shape}")
        h, w = img.shape[:2]
        msg = self.ts.types["sensor_msgs/msg/Image"](header=self._header(topic, stamp_ns, frame_id), height=h, width=w,
                                                     encoding="bgr8", is_bigendian=0, step=3 * w, data=img.reshape(-1))
        self._write(topic, "sensor_msgs/msg/Image", stamp_ns, msg)

    def compressed_image(self, topic: str, stamp_ns: int, frame_id: str, image_bgr: np.ndarray, fmt: str = "png") -> None:
        """A ``sensor_msgs/CompressedImage`` (``png``: lossless, so a replay sees the very pixels; or ``jpeg``)."""
        import cv2

        img = np.ascontiguousarray(image_bgr, dtype=np.uint8)
        if img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"image_bgr must be H x W x 3 uint8, got shape {img.shape}")
        if fmt not in ("png", "jpeg"):
            raise ValueError(f"fmt must be png or jpeg, got {fmt!r}")
        ok, buf = cv2.imencode(".png" if fmt == "png" else ".jpg", img, [cv2.IMWRITE_PNG_COMPRESSION, 1] if fmt == "png" else [])
        if not ok:
            raise ValueError(f"OpenCV could not encode a {img.shape[1]}x{img.shape[0]} image as {fmt}")
        msg = self.ts.types["sensor_msgs/msg/CompressedImage"](header=self._header(topic, stamp_ns, frame_id), format=fmt,
                                                               data=np.frombuffer(buf.tobytes(), np.uint8))
        self._write(topic, "sensor_msgs/msg/CompressedImage", stamp_ns, msg)

    def scan(self, topic: str, scan: LaserScan2D, frame_id: str) -> None:
        """A ``sensor_msgs/LaserScan`` stamped with the scan's own time."""
        r = np.asarray(scan.ranges_m, dtype=np.float32)
        n = r.size
        msg = self.ts.types["sensor_msgs/msg/LaserScan"](
            header=self._header(topic, scan.stamp_ns, frame_id), angle_min=float(scan.angle_min_rad),
            angle_max=float(scan.angle_min_rad + (n - 1) * scan.angle_increment_rad), angle_increment=float(scan.angle_increment_rad),
            time_increment=0.0, scan_time=0.0, range_min=float(scan.range_min_m), range_max=float(scan.range_max_m),
            ranges=r, intensities=np.zeros(0, np.float32))
        self._write(topic, "sensor_msgs/msg/LaserScan", scan.stamp_ns, msg)

    def odometry(self, topic: str, stamp_ns: int, pose: Pose2D, frame_id: str = "odom", child_frame_id: str = "base_footprint",
                 tf: bool = True) -> None:
        """A ``nav_msgs/Odometry`` (and, with ``tf``, the same transform on ``/tf``)."""
        T = self.ts.types
        p = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=pose.x_m, y=pose.y_m, z=0.0),
                                        orientation=self._quat(0.0, 0.0, pose.yaw_rad))
        cov = np.zeros(36, np.float64)
        msg = T["nav_msgs/msg/Odometry"](
            header=self._header(topic, stamp_ns, frame_id), child_frame_id=child_frame_id,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                                   angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                covariance=cov.copy()))
        self._write(topic, "nav_msgs/msg/Odometry", stamp_ns, msg)
        if tf:
            self.transforms("/tf", stamp_ns, [(frame_id, child_frame_id, (pose.x_m, pose.y_m, 0.0), (0.0, 0.0, pose.yaw_rad))])

    def transforms(self, topic: str, stamp_ns: int, transforms: list[tuple[str, str, tuple, tuple]]) -> None:
        """A ``tf2_msgs/TFMessage`` of ``(parent, child, (x, y, z), (roll, pitch, yaw))`` transforms
        (``/tf_static`` is written latched)."""
        T = self.ts.types
        out = []
        for parent, child, xyz, rpy in transforms:
            out.append(T["geometry_msgs/msg/TransformStamped"](
                header=self._header(topic + "/" + child, stamp_ns, parent), child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                                                           rotation=self._quat(*rpy))))
        self._write(topic, "tf2_msgs/msg/TFMessage", stamp_ns, T["tf2_msgs/msg/TFMessage"](transforms=out),
                    latching=topic.endswith("tf_static"))

    def close(self) -> Path:
        """Finish the bag and move it to its final name."""
        if self._w is not None:
            self._w.close()
            self._w = None
            os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the bag being written (the final name is left untouched)."""
        if self._w is not None:
            try:
                self._w.close()
            finally:
                self._w = None
                self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> "Ros1BagWriter":
        return self

    def __exit__(self, exc_type: Any, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
