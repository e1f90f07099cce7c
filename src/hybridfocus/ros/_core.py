"""What the ROS 1 and ROS 2 nodes share: the robot loop and its state (:class:`CuriosityCore`,
around :class:`~hybridfocus.robot.RobotLoop`), and the message callbacks (:class:`NodeShell`).

No ROS import here: the nodes create the subscriptions and publishers and say how to log and
tell the time.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..io.bag import image_from_compressed, image_from_msg
from ..io.frames import StreamToBgr
from ..mapping import SensorMount
from ..mapping.landmarks import landmarks_key
from ..navigate import CuriosityGoals, GoalDecision
from ..robot import GOAL_DECISIONS, LoopResult, RobotLoop
from ..robot.options import RobotOptions
from ..robot.tf import StaticTransforms
from ..types import LaserScan2D, Pose2D
from ._load import DIAGNOSTICS_PERIOD_S, LatestOnly, LoadStats
from .convert import (
    focus_to_msg,
    goal_to_msg,
    grid_to_msg,
    image_to_msg,
    landmarks_to_markers,
    occupancy_grid_from_msg,
    perplexity_to_msg,
    pose_from_odom,
    scan_from_msg,
    stamp_ns_of,
)

__all__ = ["CuriosityCore", "CoreOutput", "NodeShell", "GOAL_DECISIONS"]


@dataclass(frozen=True)
class CoreOutput:
    """One frame's results.

    Attributes
    ----------
    step : StepResult
        The pipeline's result (focus and perplexity describe the previous frame).
    frame_id : str
        Camera frame id of the frame the results describe.
    decision : str or None
        The hybrid decision (None for a bottom-up pipeline).
    goal : GoalDecision or None
        The goal policy's decision (None without goal seeking or before a scan and a pose).
    result : LoopResult or None
        The robot loop's whole result (described frame, matched scan and pose, landmarks placed).
    """

    step: Any
    frame_id: str
    decision: str | None
    goal: GoalDecision | None
    result: LoopResult | None = None


#: a stamp this far behind the newest one is a jump back in time (CuriosityCore.node_time)
JUMP_BACK_NS = 1_000_000_000
#: after a jump the timeline goes on this long after its newest stamp (more than the streams' lag)
JUMP_GAP_NS = 1_000_000_000


class CuriosityCore:
    """The :class:`~hybridfocus.robot.RobotLoop` of a node, fed by its callbacks (thread-safe).

    Parameters
    ----------
    pipeline : object
        ``step(image_bgr, stamp_ns)`` returning a :class:`~hybridfocus.pipeline.StepResult`.
    hfov_deg : float, optional
        Camera field of view; given, landmarks and goals are placed (once scans and poses arrive).
    goals : CuriosityGoals, optional
        Goal policy (default ``CuriosityGoals()``).
    map_resolution_m : float
        Occupancy grid cell size.
    mount : SensorMount, optional
        Camera and LiDAR poses in the robot base frame.
    map_classes : str or iterable, optional
        Only these classes become landmarks (see :class:`~hybridfocus.robot.RobotLoop`).
    options : RobotOptions, optional
        All of the loop's options at once (then ``goals``, ``map_resolution_m``, ``mount`` and
        ``map_classes`` are taken from it).
    """

    def __init__(self, pipeline: Any, *, hfov_deg: float | None = None, goals: CuriosityGoals | None = None,
                 map_resolution_m: float = 0.05, mount: SensorMount | None = None, map_classes: Any = None,
                 options: RobotOptions | None = None) -> None:
        kw = {"mount": mount, "resolution_m": map_resolution_m, "map_classes": map_classes, "goals": goals or CuriosityGoals()}
        if options is not None:
            kw = options.loop_kwargs()
        if hfov_deg is None:
            kw["goals"] = False
        self.loop = RobotLoop(pipeline, hfov_deg=hfov_deg, **kw)
        self.hfov_deg = None if hfov_deg is None else float(hfov_deg)
        #: /tf_static, and the frames the sensors' messages name: the mount follows them
        self.tf = StaticTransforms()
        self.default_mount = self.loop.mount
        self.mount_info: dict[str, Any] = {}
        self._sensor_frames: dict[str, str] = {}
        self._tf_publisher: Any = None
        self._tf_done = False
        self.odom_frame = "odom"
        self.n_frames = 0
        self.n_skipped = 0
        #: odometry and scan messages that could not be used (NaN, out of time order), per kind
        self.n_bad_messages = {"odometry": 0, "scan": 0}
        self._to_bgr = StreamToBgr()  # a 16-bit stream's shift fixed from its first frame with signal
        #: the stream's frame size (its first frame's); frames of another size with the same aspect
        #: ratio are resized to it (:meth:`stream_sized`)
        self.stream_wh: tuple[int, int] | None = None
        self._sizes_noted: set[tuple[int, int]] = set()
        self.size_note: str | None = None
        self.n_goals = 0
        self._frame_ids: dict[int, str] = {}
        self._lock = threading.Lock()
        # the node's timeline (node_time): message stamps plus an offset that grows at each jump back
        self._clock_lock = threading.Lock()
        self._offset_ns = 0
        self._newest_ns: int | None = None
        self.n_time_jumps = 0

    @property
    def pipeline(self) -> Any:
        return self.loop.pipeline

    @property
    def goals(self) -> CuriosityGoals | None:
        return self.loop.goals

    @classmethod
    def for_topics(cls, pipeline: Any, scan_topic: str | None, odom_topic: str | None, hfov_deg: float | None,
                   **kwargs: Any) -> "CuriosityCore":
        """The core of a node: goal seeking when it has both a scan and an odometry topic (and
        then the camera's ``hfov_deg``), none without either."""
        if (scan_topic is None) != (odom_topic is None):
            raise ValueError("goals need both a scan topic and an odometry topic")
        if scan_topic is not None and hfov_deg is None:
            raise ValueError("goals need the camera's horizontal field of view (hfov_deg)")
        return cls(pipeline, hfov_deg=hfov_deg if scan_topic else None, **kwargs)

    def on_tf_static(self, msg: Any) -> None:
        """A ``tf2_msgs/TFMessage`` of static transforms: the sensors' mount follows from them."""
        self.tf.add_message(msg)
        self._resolve_mount()

    def note_frames(self, **frames: str) -> None:
        """The frame ids the sensors' messages carry (``base``, ``scan``, ``camera``)."""
        changed = False
        for k, v in frames.items():
            if v and self._sensor_frames.get(k) != v:
                self._sensor_frames[k] = v
                changed = True
        if changed:
            self._resolve_mount()

    def expect_tf(self, has_publisher: Any) -> None:
        """The node listens to /tf_static. While a /tf_static publisher is connected
        (``has_publisher()``) but has not told where the camera and the LiDAR are, the described
        frames wait (at most the loop's ``max_waiting``: then the options' mount is used)."""
        self._tf_publisher = has_publisher

    def _resolve_mount(self) -> None:
        if not len(self.tf):
            return
        f = self._sensor_frames
        mount, info = self.tf.mount(f.get("base", "base_link"), f.get("scan"), f.get("camera"), self.default_mount)
        if mount != self.loop.mount:
            with self._lock:
                self.loop.set_mount(mount)
        self.mount_info = info
        if info.get("lidar_from") == "tf" and (info.get("camera_from") == "tf" or "camera" not in f):
            self._tf_done = True
            self.loop.hold_observations = False

    def on_pose(self, pose: Pose2D, frame_id: str, stamp_ns: int, child_frame_id: str = "") -> None:
        """A robot pose at ``stamp_ns``, in the odometry frame ``frame_id`` (of the base frame ``child_frame_id``)."""
        self.note_frames(base=child_frame_id)
        with self._lock:
            self.loop.add_pose(stamp_ns, pose)
        self.odom_frame = frame_id or self.odom_frame

    def on_scan(self, scan: LaserScan2D, frame_id: str = "") -> None:
        """A scan; it goes into the occupancy grid at the pose of its own stamp."""
        self.note_frames(scan=frame_id)
        with self._lock:
            self.loop.add_scan(scan)

    def node_time(self, stamp_ns: int, what: str) -> tuple[int, str | None]:
        """A message stamp on the node's timeline, which never runs backwards, and a note when it jumped.

        The loop needs increasing stamps on every stream. When a stamp lies more than
        ``JUMP_BACK_NS`` (1 s) behind the newest one seen on any stream -- a bag played in a loop,
        a clock reset, a frame stamped 0 and given the wall clock among sim-time ones -- every
        stream's stamps from then on are shifted by one common offset, so that the timeline goes
        on ``JUMP_GAP_NS`` after its newest stamp (a jump back in time is what tf2 clears its
        buffer for; here nothing is cleared). Without it, every later frame was refused as older
        than the newest. Outputs are stamped on this timeline.
        """
        with self._clock_lock:
            t = int(stamp_ns) + self._offset_ns
            note = None
            if self._newest_ns is not None and t < self._newest_ns - JUMP_BACK_NS:
                back = self._newest_ns - t
                self._offset_ns += back + JUMP_GAP_NS
                t = int(stamp_ns) + self._offset_ns
                self.n_time_jumps += 1
                note = (f"time jumped back by {back * 1e-9:.1f} s on {what} (a bag played in a loop, a clock reset?): "
                        f"stamps from now on are shifted by {self._offset_ns * 1e-9:+.1f} s so that time goes on")
            self._newest_ns = t if self._newest_ns is None else max(self._newest_ns, t)
        return t, note

    def bad_messages_note(self) -> str:
        """``", 3 odometry and 1 scan message(s) unusable"`` for the final log line (empty when none)."""
        bad = [f"{n} {kind}" for kind, n in self.n_bad_messages.items() if n]
        return f", {' and '.join(bad)} message(s) unusable" if bad else ""

    def on_image(self, raw: np.ndarray, stamp_ns: int, frame_id: str, what: str) -> CoreOutput:
        """Run one decoded frame; raises ``ValueError`` (``FrameSourceError``) for an unusable one."""
        self.note_frames(camera=frame_id)
        if self._tf_publisher is not None and not self._tf_done:
            self.loop.hold_observations = bool(self._tf_publisher())
        try:
            image = self.stream_sized(self._to_bgr(raw, what), what)
            with self._lock:
                result = self.loop.step(image, stamp_ns)
        except ValueError:
            self.n_skipped += 1
            raise
        step = result.step
        self.n_frames += 1
        self._frame_ids[step.frame_index] = frame_id
        described = self._frame_ids.get(step.perplexity_frame, frame_id) if step.perplexity_frame is not None else frame_id
        for k in [k for k in self._frame_ids if k < step.frame_index]:
            del self._frame_ids[k]
        d = result.goal
        self.n_goals += d is not None and d.status == "new"
        if self.loop.hold_observations and self.loop.n_waiting >= self.loop.max_waiting:
            self._tf_done, self.loop.hold_observations = True, False  # no usable /tf_static in time: the options' mount
        return CoreOutput(step, described, result.decision, d, result)

    def stream_sized(self, image: np.ndarray, what: str) -> np.ndarray:
        """``image`` (H, W, 3) at the stream's frame size.

        A camera reconfigured to another resolution with the same aspect ratio (binning, a driver
        restarted with another mode) sees the same field of view: its frames are resized to the
        first frame's size, so the loop, its model and the map go on, and :attr:`size_note` says
        so once per new size. Another aspect ratio is another view: refused (``ValueError``).
        """
        h, w = image.shape[:2]
        if self.stream_wh is None:
            self.stream_wh = (w, h)
            return image
        sw, sh = self.stream_wh
        if (w, h) == (sw, sh):
            return image
        if abs(w * sh - h * sw) > 0.01 * sw * h:
            raise ValueError(f"{what}: {w}x{h} frames after {sw}x{sh} ones, another aspect ratio (another field of view); "
                             "restart the node for the new camera settings")
        if (w, h) not in self._sizes_noted:
            self._sizes_noted.add((w, h))
            self.size_note = (f"{what}: the camera now sends {w}x{h} frames (the stream started at {sw}x{sh}, the same "
                              f"aspect ratio): they are resized to {sw}x{sh}")
        import cv2

        return cv2.resize(image, (sw, sh), interpolation=cv2.INTER_AREA if w > sw else cv2.INTER_LINEAR)


def _named(exc: Exception, what: str) -> str:
    """The error's text, prefixed with ``what`` unless it starts with it already."""
    text = str(exc)
    return text if text.startswith(what) else f"{what}: {text}"


class NodeShell:
    """The callbacks both nodes share: decode a message, run the core, publish the results.

    A subclass sets ``core``, ``image_topic``, the message classes ``_Image``,
    ``_PointStamped``, ``_String`` (and ``_PoseStamped`` with goals), the publishers
    ``pub_focus``, ``pub_perplexity``, ``pub_decision`` (and ``pub_goal``), and implements
    :meth:`_log_error`, :meth:`_log_info` and :meth:`_now_ns`.
    """

    core: CuriosityCore
    image_topic: str

    def _log_error(self, text: str) -> None:  # pragma: no cover - implemented by the nodes
        raise NotImplementedError

    def _log_info(self, text: str) -> None:  # pragma: no cover - implemented by the nodes
        raise NotImplementedError

    def _now_ns(self) -> int:  # pragma: no cover - implemented by the nodes
        raise NotImplementedError

    def _node_time(self, stamp_ns: int, what: str) -> int:
        """:meth:`CuriosityCore.node_time`, its note logged."""
        t, note = self.core.node_time(stamp_ns, what)
        if note is not None:
            self._log_info(f"hybridfocus: {note}")
        return t

    def _publish_diagnostics(self, status: dict[str, Any]) -> None:
        """Publish one ``diagnostic_msgs/DiagnosticArray`` (the nodes implement it; default: nothing)."""

    # ---- live under load: a mailbox and a worker (see hybridfocus.ros._load)
    _mailbox: LatestOnly | None = None
    _worker: threading.Thread | None = None
    #: the worker processes at most this many frames (``--max-frames``); later ones are ignored
    max_frames: int | None = None

    @property
    def n_dropped(self) -> int:
        """Frames received but overwritten before the loop was free for them."""
        return self._mailbox.dropped if self._mailbox is not None else 0

    @property
    def load(self) -> LoadStats:
        if getattr(self, "_load", None) is None:
            self._load = LoadStats()
        return self._load

    def start_worker(self) -> None:
        """From now on the image callback only queues the newest frame; a thread runs the loop."""
        if self._worker is not None:
            return
        self._mailbox = LatestOnly()
        self._worker = threading.Thread(target=self._work, name="hybridfocus-loop", daemon=True)
        self._worker.start()

    def stop_worker(self, timeout_s: float = 10.0) -> None:
        """Let the frame in progress finish, then stop the worker."""
        if self._mailbox is not None:
            self._mailbox.close()
        if self._worker is not None:
            self._worker.join(timeout_s)
            self._worker = None

    def _work(self) -> None:
        last = time.monotonic()
        while self._mailbox is not None and not self._mailbox.closed:
            msg = self._mailbox.get(DIAGNOSTICS_PERIOD_S / 2)
            if msg is not None and self.max_frames is not None and self.n_frames >= self.max_frames:
                msg = None
            if msg is not None:
                self._process_safely(msg)
            if time.monotonic() - last >= DIAGNOSTICS_PERIOD_S:
                last = time.monotonic()
                try:
                    self._publish_diagnostics(self.load.status(self._mailbox, self.n_skipped))
                except Exception as exc:  # diagnostics never stop the loop
                    self._log_error(f"hybridfocus: diagnostics not published: {exc}")

    @property
    def n_frames(self) -> int:
        return self.core.n_frames

    @property
    def n_skipped(self) -> int:
        return self.core.n_skipped

    @property
    def n_goals(self) -> int:
        return self.core.n_goals

    @property
    def goals(self) -> CuriosityGoals | None:
        return self.core.goals

    def on_odom(self, msg: Any) -> None:
        """Odometry callback: a robot pose (in the odometry frame) at its stamp; a bad one (NaN, out
        of time order) is logged and counted (``n_bad_messages``), never fatal to the node."""
        try:
            pose = pose_from_odom(msg)
            t = self._node_time(stamp_ns_of(msg.header) or self._now_ns(), "odometry")
            self.core.on_pose(pose, msg.header.frame_id, t, getattr(msg, "child_frame_id", ""))
        except ValueError as exc:
            self.core.n_bad_messages["odometry"] += 1
            self._log_error(f"hybridfocus: skipping an odometry message: {exc}")

    def on_external_map(self, msg: Any) -> None:
        """External map callback (``--map-topic``): the goals check clearance on it."""
        try:
            grid = occupancy_grid_from_msg(msg)
        except ValueError as exc:
            self._log_error(f"hybridfocus: skipping a map: {exc}")
            return
        with self.core._lock:
            self.core.loop.set_external_map(grid)

    def on_tf_static(self, msg: Any) -> None:
        """``/tf_static`` callback: the camera's and the LiDAR's mount."""
        try:
            self.core.on_tf_static(msg)
        except ValueError as exc:
            self._log_error(f"hybridfocus: skipping a /tf_static message: {exc}")

    def on_scan(self, msg: Any) -> None:
        """Scan callback: the scan, integrated into the occupancy grid at the pose of its stamp."""
        try:
            scan = scan_from_msg(msg)
            t = self._node_time(scan.stamp_ns or self._now_ns(), "a scan")  # an unstamped scan: its time of arrival
            if t != scan.stamp_ns:
                scan = dataclasses.replace(scan, stamp_ns=t)
            self.core.on_scan(scan, msg.header.frame_id)
        except ValueError as exc:
            self.core.n_bad_messages["scan"] += 1
            self._log_error(f"hybridfocus: skipping a scan: {exc}")

    def on_image(self, msg: Any) -> None:
        """Image callback: with the worker started, queue the frame (the newest wins); else process it here."""
        if self._mailbox is not None:
            self._mailbox.put(msg)
        else:
            self._process_safely(msg)

    def _process_safely(self, msg: Any) -> None:
        """:meth:`_process`; a frame that fails in any other way than an unusable image (counted
        there) is logged and counted with them: one bad frame never ends the node."""
        try:
            self._process(msg)
        except Exception as exc:
            self.core.n_skipped += 1
            self._log_error(f"hybridfocus: frame failed: {type(exc).__name__}: {exc}")

    #: publishers the nodes create with a scan and an odometry topic (None: not published)
    pub_landmarks: Any = None
    pub_map: Any = None
    pub_overlay: Any = None
    #: the occupancy grid is published at most this often
    map_period_s = 1.0

    @staticmethod
    def _subscribed(pub: Any) -> bool:
        count = getattr(pub, "get_num_connections", None) or getattr(pub, "get_subscription_count", None)
        return count is None or count() > 0

    def _publish_robot(self, out: CoreOutput) -> None:
        """The overlay (when someone listens), the landmarks (when the confirmed ones change) and the
        occupancy grid (at most every ``map_period_s``)."""
        res, step = out.result, out.step
        if res is None:
            return
        if self.pub_overlay is not None and res.described_image is not None and self._subscribed(self.pub_overlay):
            from ..viz import render_step

            self.pub_overlay.publish(image_to_msg(render_step(res.described_image, step), res.described_stamp_ns,
                                                  out.frame_id, self._Image))
        now = time.monotonic()
        loop = self.core.loop
        frame = self.core.odom_frame
        stamp = res.described_stamp_ns or res.stamp_ns
        if self.pub_landmarks is not None and any(lb.sighting is not None for lb in res.located):
            with self.core._lock:
                lms = loop.landmarks
            key = landmarks_key(lms)
            if key != getattr(self, "_landmarks_sent", ()):  # the confirmed landmarks changed
                self._landmarks_sent = key
                self.pub_landmarks.publish(landmarks_to_markers(lms, stamp, frame, self._MarkerArray, self._Marker))
        mapped = loop.counts["scans_mapped"]
        if self.pub_map is not None and mapped and loop.has_map and mapped != getattr(self, "_mapped_sent", 0) \
                and now - getattr(self, "_t_map", -1e9) >= self.map_period_s:
            self._t_map, self._mapped_sent = now, mapped
            with self.core._lock:
                grid = loop.grid
            self.pub_map.publish(grid_to_msg(grid, stamp, frame, self._OccupancyGrid))

    def _process(self, msg: Any) -> None:
        """Decode, step the pipeline, publish."""
        t_start = time.monotonic()
        what = f"{self.image_topic}, frame {self.n_frames + self.n_skipped}"
        try:
            raw = image_from_compressed(msg, what) if hasattr(msg, "format") else image_from_msg(msg, what)
        except ValueError as exc:
            self.core.n_skipped += 1
            self._log_error(f"hybridfocus: skipping {_named(exc, what)}")
            return
        try:
            t = self._node_time(stamp_ns_of(msg.header) or self._now_ns(), self.image_topic)
            out = self.core.on_image(raw, t, msg.header.frame_id, what)
        except ValueError as exc:  # counted by the core
            self._log_error(f"hybridfocus: skipping {_named(exc, what)}")
            return
        finally:
            if self.core.size_note is not None:
                note, self.core.size_note = self.core.size_note, None
                self._log_info(f"hybridfocus: {note}")
        step = out.step
        if step.perplexity is not None:
            self.pub_perplexity.publish(perplexity_to_msg(step.perplexity, out.frame_id, self._Image))
        if step.focus.has_focus:
            self.pub_focus.publish(focus_to_msg(step.focus, out.frame_id, self._PointStamped))
        # latency: from the stamp of the image the results describe to their publication
        described = step.perplexity.stamp_ns if step.perplexity is not None else None
        now = self._now_ns() + self.core._offset_ns  # on the node's timeline, as ``described``
        self.load.record((time.monotonic() - t_start) * 1e3, None if described is None else (now - described) * 1e-6)
        if out.decision is not None and step.perplexity is not None:
            self.pub_decision.publish(self._String(data=out.decision))
        self._publish_robot(out)
        d = out.goal
        if d is not None and d.status == "new":
            self.pub_goal.publish(goal_to_msg(d.goal, step.focus.stamp_ns, self.core.odom_frame, self._PoseStamped))
            self._log_info(f"hybridfocus: goal ({d.goal.x_m:.2f}, {d.goal.y_m:.2f}) toward a target at "
                           f"({d.target_xy_m[0]:.2f}, {d.target_xy_m[1]:.2f})")
