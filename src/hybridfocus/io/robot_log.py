"""A recorded robot's camera, LiDAR, odometry and TF, replayed in time order (L3).

:class:`RobotLogSource` is a :class:`~hybridfocus.io.bag.BagSource` (ROS 1 bag, ROS 2 bag
folder, MCAP) that, besides the camera frames it yields, hands every ``sensor_msgs/LaserScan``
and ``nav_msgs/Odometry`` message of the chosen topics to a *listener* (a
:class:`~hybridfocus.robot.RobotLoop`: ``add_scan``, ``add_pose``) in the log's order, before the
frames that follow them. A log with scans and odometry but no camera replays them alone
(:meth:`RobotLogSource.replay_sensors`).

Sensor geometry comes from the log's ``/tf_static`` when it holds the transforms from the robot
base (the odometry's ``child_frame_id``) to the scan's and the camera's frames
(:meth:`RobotLogSource.mount_from_tf`); a camera frame named ``*_optical_frame`` looks along
its z axis (REP 103), any other along its x axis.

Times: every stamp (header stamp, or the log time where it is zero) is made relative to the
first message of the chosen topics, so frames, scans and poses share one clock.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from typing import Any, Iterator

import numpy as np

from ..mapping.geometry import SensorMount
from ..robot.tf import StaticTransforms
from .bag import BagSource, stamp_ns_of
from .frames import FrameSourceError

__all__ = ["RobotLogSource", "SCAN_MSGTYPE", "ODOM_MSGTYPE", "TF_MSGTYPE"]

log = logging.getLogger(__name__)

SCAN_MSGTYPE = "sensor_msgs/msg/LaserScan"
ODOM_MSGTYPE = "nav_msgs/msg/Odometry"
TF_MSGTYPE = "tf2_msgs/msg/TFMessage"


class RobotLogSource(BagSource):
    """Camera frames of a robot log, with its scans and poses handed to a listener.

    Parameters
    ----------
    path : str or Path
        ROS 1 bag, ROS 2 bag folder or MCAP file.
    topic : str, optional
        Image topic (default: the log's only one; none needed for a log without a camera).
    scan_topic, odom_topic : str
        ``sensor_msgs/LaserScan`` and ``nav_msgs/Odometry`` topics.
    fps, max_frames
        As :class:`~hybridfocus.io.bag.BagSource` (``fps`` is refused: the sensors need the log's times).
    """

    requires_images = False

    def __init__(self, path: str | os.PathLike, topic: str | None = None, *, scan_topic: str, odom_topic: str,
                 fps: float | None = None, max_frames: int | None = None) -> None:
        if fps is not None:
            raise ValueError("--fps cannot be used with --scan/--odom: frames, scans and poses are matched by the log's own times")
        super().__init__(path, topic, None, max_frames)
        for name, t, want in (("--scan", scan_topic, SCAN_MSGTYPE), ("--odom", odom_topic, ODOM_MSGTYPE)):
            have = self.topic_types.get(t)
            if have is None:
                of = [k for k, v in self.topic_types.items() if v == want]
                raise FrameSourceError(f"{self.name} has no topic {t!r} ({name}); its {want.split('/')[-1]} topics: "
                                       f"{', '.join(sorted(of)) or 'none'}")
            if have != want:
                raise FrameSourceError(f"{self.name}: {name} {t!r} is {have}, not {want}")
        self.scan_topic, self.odom_topic = scan_topic, odom_topic
        self.has_images = self.topic is not None
        self.name = f"bag {str(path)!r}" + (f", topics {self.topic}, {scan_topic}, {odom_topic}" if self.has_images
                                           else f", topics {scan_topic}, {odom_topic} (no camera)")
        self.listener: Any = None
        self.t0_ns: int | None = None
        self.n_scans = self.n_poses = 0
        self.bad_scans = 0

    @property
    def frame_count(self) -> int | None:
        return super().frame_count if self.has_images else 0

    # ---- TF
    def _first(self, topic: str) -> Any:
        for _t, msg, _ns in self._topic_messages((topic,)):
            return msg
        return None

    def mount_from_tf(self, default: SensorMount | None = None) -> tuple[SensorMount, dict[str, Any]]:
        """The camera and LiDAR poses in the base frame from ``/tf_static`` (each falling back on
        ``default``'s, or the base origin, where the log has no transform for it).

        Returns
        -------
        mount : SensorMount
        info : dict
            The frames used and where each pose came from (for summary.json).
        """
        odom = self._first(self.odom_topic)
        base = getattr(odom, "child_frame_id", "") or "base_link"
        scan_frame = getattr(getattr(self._first(self.scan_topic), "header", None), "frame_id", "")
        cam_frame = getattr(getattr(self._first(self.topic), "header", None), "frame_id", "") if self.has_images else ""
        tf = StaticTransforms()
        for tf_topic in ("/tf_static", "tf_static"):
            if self.topic_types.get(tf_topic) == TF_MSGTYPE:
                for _t, msg, _ns in self._topic_messages((tf_topic,)):
                    tf.add_message(msg)
        return tf.mount(base, scan_frame, cam_frame, default)

    # ---- replay
    def _rel(self, ns: int) -> int:
        if self.t0_ns is None:
            self.t0_ns = ns
        return max(0, ns - self.t0_ns)

    def _events(self, images: bool) -> Iterator[tuple[str, int, Any]]:
        from ..ros.convert import pose_from_odom, scan_from_msg

        topics = (self.scan_topic, self.odom_topic) + ((self.topic,) if images else ())
        for topic, msg, log_ns in self._topic_messages(topics):
            ns = self._rel(self._stamp(msg, log_ns))
            if topic == self.scan_topic:
                try:
                    scan = scan_from_msg(msg)
                except ValueError as exc:
                    self.bad_scans += 1
                    self._lose(f"scan at {ns * 1e-9:.3f} s", str(exc))
                    continue
                self.n_scans += 1
                yield "scan", ns, dataclasses.replace(scan, stamp_ns=ns)
            elif topic == self.odom_topic:
                try:
                    pose = pose_from_odom(msg)
                except ValueError as exc:
                    self._lose(f"odometry at {ns * 1e-9:.3f} s", str(exc))
                    continue
                self.n_poses += 1
                yield "pose", ns, pose
            else:
                yield "image", ns, msg

    def _feed(self, kind: str, ns: int, value: Any) -> None:
        if self.listener is None:
            return
        if kind == "scan":
            self.listener.add_scan(value)
        else:
            self.listener.add_pose(ns, value)

    def replay_sensors(self) -> None:
        """Hand every scan and pose to the listener (a log without a camera, or to build the map alone)."""
        with self._read_errors():
            for kind, ns, value in self._events(images=False):
                self._feed(kind, ns, value)

    def _frames(self) -> Iterator[tuple[int | None, np.ndarray]]:
        if not self.has_images:
            raise FrameSourceError(f"{self.name} holds no camera topic; replay its scans and odometry with replay_sensors()")
        i = 0
        with self._read_errors():
            for kind, ns, value in self._events(images=True):
                if kind == "image":
                    yield ns, self._decode(value, i)
                    i += 1
                else:
                    self._feed(kind, ns, value)
