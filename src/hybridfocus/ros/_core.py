"""What the ROS 1 and ROS 2 nodes share: the pipeline, the goal seeking and their state.

No ROS import here: the nodes decode messages, call :class:`CuriosityCore` and publish what
it returns.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..io.frames import _to_bgr
from ..mapping import CameraIntrinsics, OccupancyMapper
from ..mapping.semantic import locate_focus
from ..navigate import CuriosityGoals, GoalDecision
from ..types import LaserScan2D, Pose2D

__all__ = ["CuriosityCore", "CoreOutput", "GOAL_DECISIONS"]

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
