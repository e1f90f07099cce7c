"""Conversions between hybridfocus types and ROS 1 messages (no ROS import here).

Each converter fills an instance of the message class it is given (``rospy``'s generated
classes, or any object with the same fields), so the conversions are tested by round trips
without a ROS installation. They serve ROS 1 (``rospy``) and ROS 2 (``rclpy``) messages alike:
stamps are integer nanoseconds, a ROS 1 header stamp has ``secs`` / ``nsecs``, a ROS 2 one
``sec`` / ``nanosec``; ROS 2 byte and float arrays are filled as ``array.array`` (what rclpy
stores without a per-element check).

==========================  ===============================  ==================================
message                     to ROS                           from ROS
==========================  ===============================  ==================================
``sensor_msgs/Image``       :func:`image_to_msg` (bgr8)      :func:`hybridfocus.io.bag.image_from_msg`
``sensor_msgs/Image``       :func:`perplexity_to_msg`        :func:`perplexity_from_msg`
(32FC1, one pixel a cell)
``geometry_msgs/PointStamped``  :func:`focus_to_msg`         :func:`focus_from_msg`
``sensor_msgs/LaserScan``   :func:`scan_to_msg`              :func:`scan_from_msg`
``nav_msgs/Odometry``       :func:`odom_to_msg`              :func:`pose_from_odom`
``geometry_msgs/PoseStamped``   :func:`goal_to_msg`          :func:`pose_from_pose_stamped`
``nav_msgs/OccupancyGrid``  :func:`grid_to_msg`              :func:`grid_from_msg` (states)
``visualization_msgs/       :func:`landmarks_to_markers`     :func:`landmarks_from_markers`
MarkerArray``
==========================  ===============================  ==================================
"""

from __future__ import annotations

import array
import math
from typing import Any, Callable

import numpy as np

from ..io.bag import image_from_msg, message_pixels, stamp_ns_of
from ..mapping.occupancy import OccupancyGrid
from ..types import FocusPoint, LaserScan2D, PerplexityMap, Pose2D

__all__ = ["CONVERTERS", "image_to_msg", "perplexity_to_msg", "perplexity_from_msg", "focus_to_msg", "focus_from_msg",
           "scan_to_msg", "scan_from_msg", "odom_to_msg", "pose_from_odom", "goal_to_msg", "pose_from_pose_stamped",
           "set_stamp", "stamp_ns_of", "grid_to_msg", "grid_from_msg", "landmarks_to_markers", "landmarks_from_markers", "occupancy_grid_from_msg"]


def _is_ros2(header: Any) -> bool:
    return hasattr(header.stamp, "nanosec")


def set_stamp(header: Any, stamp_ns: int, frame_id: str) -> None:
    """Fill a ``std_msgs/Header``: stamp (ROS 1 ``secs``/``nsecs`` or ROS 2 ``sec``/``nanosec``), frame id."""
    if stamp_ns < 0:
        raise ValueError(f"stamp_ns must be >= 0 for a ROS time, got {stamp_ns}")
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    if _is_ros2(header):
        header.stamp.sec, header.stamp.nanosec = sec, nsec
    else:
        header.stamp.secs, header.stamp.nsecs = sec, nsec
    header.frame_id = frame_id


def _bytes_field(header: Any, data: bytes) -> Any:
    return array.array("B", data) if _is_ros2(header) else data


def image_to_msg(image_bgr: np.ndarray, stamp_ns: int, frame_id: str, image_cls: Callable[[], Any]) -> Any:
    """A ``sensor_msgs/Image`` (bgr8) of an H x W x 3 uint8 BGR image."""
    img = np.ascontiguousarray(image_bgr)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"image_bgr must be H x W x 3 uint8, got shape {img.shape} dtype {img.dtype}")
    msg = image_cls()
    set_stamp(msg.header, stamp_ns, frame_id)
    msg.height, msg.width = img.shape[:2]
    msg.encoding = "bgr8"
    msg.is_bigendian = 0
    msg.step = img.shape[1] * 3
    msg.data = _bytes_field(msg.header, img.tobytes())
    return msg


def perplexity_to_msg(pmap: PerplexityMap, frame_id: str, image_cls: Callable[[], Any]) -> Any:
    """A 32FC1 ``sensor_msgs/Image`` of a perplexity map: one pixel per cell, NaN for empty cells."""
    v = np.ascontiguousarray(pmap.values, dtype="<f4")
    msg = image_cls()
    set_stamp(msg.header, pmap.stamp_ns, frame_id)
    msg.height, msg.width = v.shape
    msg.encoding = "32FC1"
    msg.is_bigendian = 0
    msg.step = v.shape[1] * 4
    msg.data = _bytes_field(msg.header, v.tobytes())
    return msg


def perplexity_from_msg(msg: Any, cell_size_px: int, kind: str = "topic") -> PerplexityMap:
    """Inverse of :func:`perplexity_to_msg` (the cell size is not in the message)."""
    if msg.encoding != "32FC1":
        raise ValueError(f"a perplexity image is 32FC1, got {msg.encoding!r}")
    values = message_pixels(msg, 1, np.float32, "perplexity image")[:, :, 0]
    return PerplexityMap(values, int(cell_size_px), stamp_ns_of(msg.header), kind)


def focus_to_msg(focus: FocusPoint, frame_id: str, point_cls: Callable[[], Any]) -> Any:
    """A ``geometry_msgs/PointStamped``: x, y the focus in image pixels, z its score.

    Only a focus that exists can be converted (``focus.has_focus``).
    """
    if not focus.has_focus:
        raise ValueError("there is no focus to publish (focus.has_focus is False)")
    msg = point_cls()
    set_stamp(msg.header, focus.stamp_ns, frame_id)
    msg.point.x, msg.point.y = (float(v) for v in focus.xy_px)
    msg.point.z = float(focus.score)
    return msg


def focus_from_msg(msg: Any, source: str = "bottom_up") -> FocusPoint:
    """Inverse of :func:`focus_to_msg` (region and box are not in the message)."""
    return FocusPoint(np.array([msg.point.x, msg.point.y], np.float64), float(msg.point.z), source, stamp_ns_of(msg.header))


def scan_to_msg(scan: LaserScan2D, frame_id: str, scan_cls: Callable[[], Any]) -> Any:
    """A ``sensor_msgs/LaserScan`` of a :class:`LaserScan2D` (non-finite ranges stay as they are)."""
    msg = scan_cls()
    set_stamp(msg.header, scan.stamp_ns, frame_id)
    n = scan.ranges_m.size
    msg.angle_min = float(scan.angle_min_rad)
    msg.angle_increment = float(scan.angle_increment_rad)
    msg.angle_max = float(scan.angle_min_rad + (n - 1) * scan.angle_increment_rad)
    msg.range_min, msg.range_max = float(scan.range_min_m), float(scan.range_max_m)
    r = np.asarray(scan.ranges_m, dtype=np.float32)
    msg.ranges = array.array("f", r.tobytes()) if _is_ros2(msg.header) else [float(v) for v in r]
    return msg


def scan_from_msg(msg: Any) -> LaserScan2D:
    """A :class:`LaserScan2D` of a ``sensor_msgs/LaserScan`` (its validation applies)."""
    return LaserScan2D(np.asarray(msg.ranges, dtype=np.float32), float(msg.angle_min), float(msg.angle_increment),
                       float(msg.range_min), float(msg.range_max), stamp_ns_of(msg.header))


def _yaw_of(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _set_yaw(q: Any, yaw_rad: float) -> None:
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0)


def odom_to_msg(pose: Pose2D, stamp_ns: int, frame_id: str, odom_cls: Callable[[], Any]) -> Any:
    """A ``nav_msgs/Odometry`` holding a planar pose (twist left zero)."""
    msg = odom_cls()
    set_stamp(msg.header, stamp_ns, frame_id)
    msg.pose.pose.position.x, msg.pose.pose.position.y = pose.x_m, pose.y_m
    _set_yaw(msg.pose.pose.orientation, pose.yaw_rad)
    return msg


def pose_from_odom(msg: Any) -> Pose2D:
    """The planar pose (x, y, yaw about z) of a ``nav_msgs/Odometry``, in its header frame."""
    p = msg.pose.pose
    return Pose2D(float(p.position.x), float(p.position.y), _yaw_of(p.orientation))


def goal_to_msg(goal: Pose2D, stamp_ns: int, frame_id: str, pose_cls: Callable[[], Any]) -> Any:
    """A ``geometry_msgs/PoseStamped`` goal (what ``move_base_simple/goal`` takes)."""
    msg = pose_cls()
    set_stamp(msg.header, stamp_ns, frame_id)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = goal.x_m, goal.y_m, 0.0
    _set_yaw(msg.pose.orientation, goal.yaw_rad)
    return msg


def pose_from_pose_stamped(msg: Any) -> Pose2D:
    """Inverse of :func:`goal_to_msg`."""
    return Pose2D(float(msg.pose.position.x), float(msg.pose.position.y), _yaw_of(msg.pose.orientation))


def grid_to_msg(grid: OccupancyGrid, stamp_ns: int, frame_id: str, grid_cls: Callable[[], Any]) -> Any:
    """A ``nav_msgs/OccupancyGrid``: -1 unknown, 0 free, 100 occupied, row-major from the origin cell."""
    msg = grid_cls()
    set_stamp(msg.header, stamp_ns, frame_id)
    rows, cols = grid.shape
    info = msg.info
    info.resolution = float(grid.resolution_m)
    info.width, info.height = int(cols), int(rows)
    info.origin.position.x, info.origin.position.y, info.origin.position.z = grid.origin_xy_m[0], grid.origin_xy_m[1], 0.0
    _set_yaw(info.origin.orientation, 0.0)
    st = np.ascontiguousarray(grid.states(), dtype=np.int8).reshape(-1)
    msg.data = array.array("b", st.tobytes()) if _is_ros2(msg.header) else st.tolist()
    return msg


def grid_from_msg(msg: Any) -> tuple[np.ndarray, float, tuple[float, float]]:
    """Cell states (rows, cols) int8, resolution and origin of a ``nav_msgs/OccupancyGrid``."""
    info = msg.info
    st = np.asarray(msg.data, dtype=np.int8).reshape(int(info.height), int(info.width))
    return st, float(info.resolution), (float(info.origin.position.x), float(info.origin.position.y))


def occupancy_grid_from_msg(msg: Any) -> OccupancyGrid:
    """An :class:`OccupancyGrid` of a ``nav_msgs/OccupancyGrid`` (an external ``/map``): occupied
    (>= 65) and free (0..19, map_server's thresholds) cells get log-odds of their probability,
    unknown (-1) 0. The map's origin rotation is taken as zero (as map_server writes it)."""
    st, res, origin = grid_from_msg(msg)
    p = np.where(st < 0, 50, np.clip(st, 1, 99)).astype(np.float64) / 100.0
    lo = np.log(p / (1 - p)).astype(np.float32)
    lo[(st >= 20) & (st < 65)] = 0.0
    return OccupancyGrid(lo, res, origin)


#: Marker types and actions (visualization_msgs/Marker)
_SPHERE, _TEXT, _ADD, _DELETEALL = 2, 9, 0, 3


def landmarks_to_markers(landmarks: list, stamp_ns: int, frame_id: str, array_cls: Callable[[], Any],
                         marker_cls: Callable[[], Any]) -> Any:
    """A ``visualization_msgs/MarkerArray``: a DELETEALL, then per landmark a sphere in its class
    colour (id 2k) and a text label ``class (sightings)`` above it (id 2k + 1), in ``frame_id``."""
    from ..io.maps import class_colour_bgr, landmark_records

    out = array_cls()
    clear = marker_cls()
    set_stamp(clear.header, stamp_ns, frame_id)
    clear.ns, clear.action = "hybridfocus/landmarks", _DELETEALL
    markers = [clear]
    for k, rec in enumerate(landmark_records(landmarks)):
        b, g, r = class_colour_bgr(rec["class"])
        for j, (typ, z, scale) in enumerate(((_SPHERE, 0.15, 0.2), (_TEXT, 0.45, 0.15))):
            m = marker_cls()
            set_stamp(m.header, stamp_ns, frame_id)
            m.ns, m.id, m.type, m.action = "hybridfocus/landmarks", 2 * k + j, typ, _ADD
            m.pose.position.x, m.pose.position.y, m.pose.position.z = float(rec["x_m"]), float(rec["y_m"]), z
            _set_yaw(m.pose.orientation, 0.0)
            m.scale.x = m.scale.y = m.scale.z = scale
            m.color.r, m.color.g, m.color.b, m.color.a = r / 255.0, g / 255.0, b / 255.0, 1.0
            if typ == _TEXT:
                m.text = f"{rec['class']} ({rec['n']})"
            markers.append(m)
    out.markers = markers
    return out


def landmarks_from_markers(msg: Any) -> list[dict]:
    """``[{class, x_m, y_m, n}]`` from the text markers of :func:`landmarks_to_markers`."""
    out = []
    for m in msg.markers:
        if m.type == _TEXT and m.action == _ADD:
            label, _, n = m.text.rpartition(" (")
            out.append({"class": label, "x_m": float(m.pose.position.x), "y_m": float(m.pose.position.y), "n": int(n.rstrip(")"))})
    return out


#: (ROS type, what) -> (to ROS, from ROS)
CONVERTERS: dict[tuple[str, str], tuple[Callable[..., Any], Callable[..., Any]]] = {
    ("sensor_msgs/Image", "image"): (image_to_msg, image_from_msg),
    ("sensor_msgs/Image", "perplexity"): (perplexity_to_msg, perplexity_from_msg),
    ("geometry_msgs/PointStamped", "focus"): (focus_to_msg, focus_from_msg),
    ("sensor_msgs/LaserScan", "scan"): (scan_to_msg, scan_from_msg),
    ("nav_msgs/Odometry", "pose"): (odom_to_msg, pose_from_odom),
    ("geometry_msgs/PoseStamped", "goal"): (goal_to_msg, pose_from_pose_stamped),
    ("nav_msgs/OccupancyGrid", "map"): (grid_to_msg, grid_from_msg),
    ("visualization_msgs/MarkerArray", "landmarks"): (landmarks_to_markers, landmarks_from_markers),
}

