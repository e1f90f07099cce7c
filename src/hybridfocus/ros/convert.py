"""Conversions between hybridfocus types and ROS 1 messages (no ROS import here).

Each converter fills an instance of the message class it is given (``rospy``'s generated
classes, or any object with the same fields), so the conversions are tested by round trips
without a ROS installation. Stamps are integer nanoseconds; a ROS 1 header stamp has
``secs`` / ``nsecs``.

==========================  ===============================  ==================================
message                     to ROS                           from ROS
==========================  ===============================  ==================================
``sensor_msgs/Image``       :func:`image_to_msg` (bgr8)      :func:`hybridfocus.io.bag.image_from_msg`
``sensor_msgs/Image``       :func:`perplexity_to_msg`        :func:`perplexity_from_msg`
(32FC1, one pixel a cell)
``geometry_msgs/PointStamped``  :func:`focus_to_msg`         :func:`focus_from_msg`
==========================  ===============================  ==================================
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from ..io.bag import image_from_msg
from ..types import FocusPoint, PerplexityMap

__all__ = ["CONVERTERS", "image_to_msg", "perplexity_to_msg", "perplexity_from_msg", "focus_to_msg", "focus_from_msg",
           "set_stamp", "stamp_ns_of"]


def set_stamp(header: Any, stamp_ns: int, frame_id: str) -> None:
    """Fill a ROS 1 ``std_msgs/Header`` (``stamp.secs``, ``stamp.nsecs``, ``frame_id``)."""
    if stamp_ns < 0:
        raise ValueError(f"stamp_ns must be >= 0 for a ROS time, got {stamp_ns}")
    header.stamp.secs, header.stamp.nsecs = divmod(int(stamp_ns), 1_000_000_000)
    header.frame_id = frame_id


def stamp_ns_of(header: Any) -> int:
    """Integer nanoseconds of a ROS 1 header stamp."""
    return int(header.stamp.secs) * 1_000_000_000 + int(header.stamp.nsecs)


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
    msg.data = img.tobytes()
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
    msg.data = v.tobytes()
    return msg


def perplexity_from_msg(msg: Any, cell_size_px: int, kind: str = "topic") -> PerplexityMap:
    """Inverse of :func:`perplexity_to_msg` (the cell size is not in the message)."""
    if msg.encoding != "32FC1":
        raise ValueError(f"a perplexity image is 32FC1, got {msg.encoding!r}")
    order = ">" if msg.is_bigendian else "<"
    rows = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)[:, : msg.width * 4]
    values = np.ascontiguousarray(rows).view(order + "f4").astype(np.float32).reshape(msg.height, msg.width)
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


#: (ROS type, what) -> (to ROS, from ROS)
CONVERTERS: dict[tuple[str, str], tuple[Callable[..., Any], Callable[..., Any]]] = {
    ("sensor_msgs/Image", "image"): (image_to_msg, image_from_msg),
    ("sensor_msgs/Image", "perplexity"): (perplexity_to_msg, perplexity_from_msg),
    ("geometry_msgs/PointStamped", "focus"): (focus_to_msg, focus_from_msg),
}

