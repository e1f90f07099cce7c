"""What the ROS 1 and ROS 2 nodes share: the pipeline, the goal seeking and their state
(:class:`CuriosityCore`), and the message callbacks (:class:`NodeShell`).

No ROS import here: the nodes create the subscriptions and publishers and say how to log and
tell the time.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..io.bag import image_from_compressed, image_from_msg
from ..io.frames import _to_bgr
from ..mapping import CameraIntrinsics, OccupancyMapper
from ..mapping.semantic import locate_focus
from ..navigate import CuriosityGoals, GoalDecision
from ..types import LaserScan2D, Pose2D
from .convert import focus_to_msg, goal_to_msg, perplexity_to_msg, pose_from_odom, scan_from_msg, stamp_ns_of

__all__ = ["CuriosityCore", "CoreOutput", "NodeShell", "GOAL_DECISIONS"]

#: hybrid decisions worth driving to
GOAL_DECISIONS = ("novel_target", "object_of_interest")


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
    """

    step: Any
    frame_id: str
    decision: str | None
    goal: GoalDecision | None


class CuriosityCore:
    """Pipeline plus optional goal seeking, fed by node callbacks (thread-safe).

    Parameters
    ----------
    pipeline : object
        ``step(image_bgr, stamp_ns)`` returning a :class:`~hybridfocus.pipeline.StepResult`.
    hfov_deg : float, optional
        Camera field of view; given, goals are sought (once a scan and a pose have arrived).
    goals : CuriosityGoals, optional
        Goal policy (default ``CuriosityGoals()``).
    map_resolution_m : float
        Occupancy grid cell size.
    """

    def __init__(self, pipeline: Any, *, hfov_deg: float | None = None, goals: CuriosityGoals | None = None,
                 map_resolution_m: float = 0.05) -> None:
        self.pipeline = pipeline
        self.hfov_deg = None if hfov_deg is None else float(hfov_deg)
        self.goals = None if hfov_deg is None else (CuriosityGoals() if goals is None else goals)
        self.mapper = OccupancyMapper(map_resolution_m)
        self.scan: LaserScan2D | None = None
        self.pose: Pose2D | None = None
        self.odom_frame = "odom"
        self.n_frames = 0
        self.n_skipped = 0
        self.n_goals = 0
        self._frame_ids: dict[int, str] = {}
        self._lock = threading.Lock()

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

    def on_pose(self, pose: Pose2D, frame_id: str) -> None:
        """The latest robot pose, in the odometry frame ``frame_id``."""
        self.pose = pose
        self.odom_frame = frame_id or self.odom_frame

    def on_scan(self, scan: LaserScan2D) -> None:
        """The latest scan, integrated into the occupancy grid at the latest pose."""
        with self._lock:
            self.scan = scan
            if self.pose is not None and self.goals is not None:
                self.mapper.update(scan, self.pose)

    def on_image(self, raw: np.ndarray, stamp_ns: int, frame_id: str, what: str) -> CoreOutput:
        """Run one decoded frame; raises ``ValueError`` (``FrameSourceError``) for an unusable one."""
        try:
            image = _to_bgr(raw, what)
            with self._lock:
                step = self.pipeline.step(image, stamp_ns)
        except ValueError:
            self.n_skipped += 1
            raise
        self.n_frames += 1
        self._frame_ids[step.frame_index] = frame_id
        described = self._frame_ids.get(step.perplexity_frame, frame_id) if step.perplexity_frame is not None else frame_id
        for k in [k for k in self._frame_ids if k < step.frame_index]:
            del self._frame_ids[k]
        decision = getattr(step, "decision", None)
        decision = decision if isinstance(decision, str) else None
        goal = self._seek(step, decision, image.shape[1::-1]) if self.goals is not None else None
        return CoreOutput(step, described, decision, goal)

    def _seek(self, step: Any, decision: str | None, image_wh: tuple[int, int]) -> GoalDecision | None:
        if self.scan is None or self.pose is None:
            return None
        target = None
        if step.focus.has_focus and (decision is None or decision in GOAL_DECISIONS):
            cam = CameraIntrinsics.from_hfov(self.hfov_deg, *image_wh)
            located = locate_focus(step.focus, self.scan, self.pose, cam)
            target = None if located.sighting is None else located.sighting.xy_m
        with self._lock:
            d = self.goals.update(target, self.pose, self.mapper.grid)
        self.n_goals += d.status == "new"
        return d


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
        """Odometry callback: the latest robot pose (in the odometry frame)."""
        self.core.on_pose(pose_from_odom(msg), msg.header.frame_id)

    def on_scan(self, msg: Any) -> None:
        """Scan callback: the latest scan, integrated into the occupancy grid."""
        try:
            self.core.on_scan(scan_from_msg(msg))
        except ValueError as exc:
            self._log_error(f"hybridfocus: skipping a scan: {exc}")

    def on_image(self, msg: Any) -> None:
        """Image callback: decode, step the pipeline, publish."""
        what = f"{self.image_topic}, frame {self.n_frames + self.n_skipped}"
        try:
            raw = image_from_compressed(msg, what) if hasattr(msg, "format") else image_from_msg(msg, what)
        except ValueError as exc:
            self.core.n_skipped += 1
            self._log_error(f"hybridfocus: skipping {what}: {exc}")
            return
        try:
            out = self.core.on_image(raw, stamp_ns_of(msg.header) or self._now_ns(), msg.header.frame_id, what)
        except ValueError as exc:  # counted by the core
            self._log_error(f"hybridfocus: skipping {what}: {exc}")
            return
        step = out.step
        if step.perplexity is not None:
            self.pub_perplexity.publish(perplexity_to_msg(step.perplexity, out.frame_id, self._Image))
        if step.focus.has_focus:
            self.pub_focus.publish(focus_to_msg(step.focus, out.frame_id, self._PointStamped))
        if out.decision is not None and step.perplexity is not None:
            self.pub_decision.publish(self._String(data=out.decision))
        d = out.goal
        if d is not None and d.status == "new":
            self.pub_goal.publish(goal_to_msg(d.goal, step.focus.stamp_ns, self.core.odom_frame, self._PoseStamped))
            self._log_info(f"hybridfocus: goal ({d.goal.x_m:.2f}, {d.goal.y_m:.2f}) toward a target at "
                           f"({d.target_xy_m[0]:.2f}, {d.target_xy_m[1]:.2f})")
