"""The robot loop: camera + LiDAR + pose -> focus, semantic map and goals (L2).

:class:`RobotLoop` is what the CLI (recordings), the simulator and both ROS nodes run. One
call of :meth:`RobotLoop.step` takes a camera frame; scans and poses come in beside it
(:meth:`~RobotLoop.add_scan`, :meth:`~RobotLoop.add_pose`, or with the frame), at their own
rates. The pipeline's focus describes the *previous* frame (ROST refines a frame's topics
before it scores them), so everything that places the focus uses that frame's stamp:

1. the pipeline steps (bottom-up, or hybrid with its detector, held inside);
2. the robot pose at the described frame's stamp is interpolated from the odometry, the scan
   nearest that stamp (within ``scan_tolerance_s``) is taken — never simply "the latest";
3. the described frame's boxes and its curious focus are placed with that scan, at the pose of
   the scan's own time; the camera's pose at the image's time is expressed in the robot frame
   of the scan's time, so a robot that turned between the two still puts the object where it is;
4. the goal policy turns a curious focus into a navigation goal.

Every scan goes into the occupancy grid once, at the pose interpolated at its stamp, as soon as
odometry covers that stamp. Likewise a described frame is placed once odometry has passed its
stamp and the scan nearest it has arrived (live sensors arrive late: on a loaded robot the
odometry of a frame may come after the next image); until then it waits, and the step that
places it reports it (:attr:`LoopResult.pose` / ``located``). :meth:`RobotLoop.flush` places what
is left at the end. What could not be matched is counted in :attr:`RobotLoop.counts`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import check_int, check_nonneg
from ..geometry import PinholeCamera
from ..mapping.geometry import SensorMount
from ..mapping.landmarks import Landmark
from ..mapping.occupancy import OccupancyGrid
from ..mapping.semantic import LocatedBox, SemanticMapper, locate_focus
from ..navigate import CuriosityGoals, GoalDecision
from ..types import FocusPoint, LaserScan2D, Pose2D
from .sync import PoseTrack, ScanTrack, compose, inverse

__all__ = ["RobotLoop", "LoopResult", "GOAL_DECISIONS"]

#: hybrid decisions worth driving to (a bottom-up pipeline's focus always is)
GOAL_DECISIONS = ("novel_target", "object_of_interest")

_COUNTS = ("frames", "frames_without_pose", "frames_without_scan", "scans", "scans_mapped", "scans_without_pose",
           "poses", "sightings", "goals_new")


@dataclass(frozen=True, eq=False)
class _Observation:
    """What a described frame gave, waiting for the pose and the scan of its time."""

    stamp_ns: int
    detections: Any
    focus: Any
    decision: str | None
    seek: bool = True  # False: boxes of an earlier image only (the detector ran beside the loop); no goal step


@dataclass(frozen=True, eq=False)
class LoopResult:
    """One frame's results.

    Attributes
    ----------
    frame_index, stamp_ns : int
        The frame just given to :meth:`RobotLoop.step`.
    step : StepResult
        The pipeline's result (``HybridStepResult`` for a hybrid pipeline).
    described_index, described_stamp_ns : int or None
        The frame the focus, the score map and the detections describe (None for frame 0).
    described_image : ndarray, shape (H, W, 3), uint8, or None
        Its image, BGR.
    decision : str or None
        The hybrid decision (None for a bottom-up pipeline).
    pose : Pose2D or None
        Robot pose at the described frame's stamp (None when odometry does not cover it).
    scan : LaserScan2D or None
        The scan matched to the described frame.
    located : list of LocatedBox
        What the described frame's boxes and curious focus gave (empty without scan, pose or camera).
    goal : GoalDecision or None
        The goal policy's decision (None without goal seeking, pose or scan).
    """

    frame_index: int
    stamp_ns: int
    step: Any
    described_index: int | None
    described_stamp_ns: int | None
    described_image: np.ndarray | None
    decision: str | None
    pose: Pose2D | None = None
    scan: LaserScan2D | None = None
    located: list[LocatedBox] = field(default_factory=list)
    goal: GoalDecision | None = None

    @property
    def focus(self) -> Any:
        return self.step.focus


class RobotLoop:
    """Pipeline + sensor matching + semantic map + goals (see the module docstring).

    Parameters
    ----------
    pipeline : object
        ``step(image_bgr, stamp_ns)`` returning a :class:`~hybridfocus.pipeline.StepResult`
        (:class:`~hybridfocus.pipeline.BottomUpPipeline` or :class:`~hybridfocus.hybrid_pipeline.HybridPipeline`).
    camera : PinholeCamera, optional
        The camera. Without it (and without ``hfov_deg``) nothing is placed on the map: the
        grid is built from the scans alone.
    hfov_deg : float, optional
        Horizontal field of view: the camera is built from it and the first frame's size.
    focal_px : float, optional
        Or the focal length in pixels (square pixels, centred principal point).
    mount : SensorMount, optional
        Camera and LiDAR poses in the robot base frame (from TF or options; default: both at
        the base origin, looking forward).
    resolution_m : float
        Occupancy grid cell size.
    goals : CuriosityGoals or bool
        The goal policy; ``True``: ``CuriosityGoals()``; ``False``: no goals.
    scan_tolerance_s : float
        A scan farther than this in time from the described frame is not used for it.
    pose_hold_s : float
        Odometry is held this long past its newest (or before its oldest) message.
    min_sightings, gate_m, locate_kwargs
        Landmarks: see :class:`~hybridfocus.mapping.SemanticMapper`.
    map_classes : str or iterable of str, optional
        Only detections of these classes become landmarks, and a curious focus only when the list
        holds ``curious`` (default: every class the detector reports, and curious landmarks).
    max_waiting : int
        Described frames waiting for their pose and scan (live sensors arrive late or out of
        order); beyond this the oldest is placed with what has arrived.
    max_pending_scans : int
        Scans waiting for odometry to cover their stamp; beyond this the oldest is placed
        with the pose held, or counted as without pose.
    """

    def __init__(
        self,
        pipeline: Any,
        *,
        camera: PinholeCamera | None = None,
        hfov_deg: float | None = None,
        focal_px: float | None = None,
        mount: SensorMount | None = None,
        resolution_m: float = 0.05,
        goals: CuriosityGoals | bool = True,
        scan_tolerance_s: float = 0.15,
        pose_hold_s: float = 0.2,
        min_sightings: int = 3,
        gate_m: float = 0.4,
        locate_kwargs: dict | None = None,
        max_pending_scans: int = 64,
        map_classes: Any = None,
        max_waiting: int = 32,
    ) -> None:
        if pipeline is not None and not callable(getattr(pipeline, "step", None)):
            raise TypeError(f"pipeline must have step(image_bgr, stamp_ns), got {type(pipeline).__name__}")
        if camera is not None and not isinstance(camera, PinholeCamera):
            raise TypeError(f"camera must be PinholeCamera, got {type(camera).__name__}")
        if hfov_deg is not None and not 0.0 < float(hfov_deg) < 180.0:
            raise ValueError(f"hfov_deg must be in (0, 180), got {hfov_deg}")
        if focal_px is not None and not (math.isfinite(float(focal_px)) and float(focal_px) > 0):
            raise ValueError(f"focal_px must be > 0, got {focal_px}")
        if hfov_deg is not None and focal_px is not None:
            raise ValueError("give hfov_deg or focal_px, not both")
        if mount is not None and not isinstance(mount, SensorMount):
            raise TypeError(f"mount must be SensorMount, got {type(mount).__name__}")
        self.pipeline = pipeline
        self.hfov_deg = None if hfov_deg is None else float(hfov_deg)
        self.focal_px = None if focal_px is None else float(focal_px)
        self.mount = mount or SensorMount()
        if goals is True:
            goals = CuriosityGoals()
        if goals is not False and not isinstance(goals, CuriosityGoals):
            raise TypeError(f"goals must be CuriosityGoals or a bool, got {type(goals).__name__}")
        self.goals = goals or None
        self.mapper = SemanticMapper(camera, mount=self.mount, resolution_m=resolution_m, gate_m=gate_m,
                                     min_sightings=min_sightings, locate_kwargs=locate_kwargs)
        self.poses = PoseTrack(hold_s=pose_hold_s)
        self.scans = ScanTrack(tolerance_s=scan_tolerance_s)
        self.max_pending_scans = check_int("max_pending_scans", max_pending_scans, minimum=1)
        self.max_waiting = check_int("max_waiting", max_waiting, minimum=1)
        #: True while the sensors' mount is not known yet (a live node waiting for /tf_static):
        #: described frames wait (at most ``max_waiting`` of them) instead of being placed with a guess
        self.hold_observations = False
        #: a map from elsewhere for the goals (:meth:`set_external_map`), or None
        self.external_map: OccupancyGrid | None = None
        if isinstance(map_classes, str):
            map_classes = [c.strip() for c in map_classes.split(",") if c.strip()]
        self.map_classes = None if map_classes is None else frozenset(str(c) for c in map_classes)
        check_nonneg("scan_tolerance_s", scan_tolerance_s)
        self.reset(pipeline=False)

    # ---- state
    def reset(self, pipeline: bool = True) -> "RobotLoop":
        """Start a new run: empty map, no sensors, no goal (and a fresh pipeline unless ``pipeline=False``)."""
        if pipeline and callable(getattr(self.pipeline, "reset", None)):
            self.pipeline.reset()
        self.mapper.reset()
        self.poses.reset()
        self.scans.reset()
        if self.goals is not None:
            self.goals.reset()
        self._pending: list[LaserScan2D] = []
        self._waiting: list[_Observation] = []
        self._prev: tuple[int, int, np.ndarray] | None = None
        self._index = 0
        self.counts: dict[str, int] = {k: 0 for k in _COUNTS}
        return self

    @property
    def camera(self) -> PinholeCamera | None:
        return self.mapper.camera

    @property
    def bottom_up(self) -> Any:
        """The bottom-up pipeline (itself, or the hybrid pipeline's)."""
        return getattr(self.pipeline, "bottom_up", self.pipeline)

    @property
    def has_map(self) -> bool:
        """True once a scan with a usable return reached the loop's own grid."""
        return self.mapper.occupancy_.has_map

    @property
    def grid(self) -> OccupancyGrid:
        """The occupancy grid so far (built from the scans); a ValueError before :attr:`has_map`."""
        return self.mapper.occupancy_.grid

    def set_external_map(self, grid: OccupancyGrid | None) -> None:
        """A map from elsewhere (gmapping, slam_toolbox: ``/map``) for the goals' clearance checks
        instead of the loop's own grid; None goes back to the own grid. Landmarks still use the scans."""
        if grid is not None and not isinstance(grid, OccupancyGrid):
            raise TypeError(f"grid must be an OccupancyGrid, got {type(grid).__name__}")
        self.external_map = grid

    @property
    def landmarks(self) -> list[Landmark]:
        """Confirmed landmarks (seen at least ``min_sightings`` times)."""
        return self.mapper.landmarks_.confirmed(self.mapper.min_sightings)

    @property
    def n_waiting(self) -> int:
        """Described frames waiting for the pose and the scan of their time."""
        return len(self._waiting)

    @property
    def latest_pose(self) -> Pose2D | None:
        t = self.poses.last_stamp_ns
        return None if t is None else self.poses.at(t)

    def set_mount(self, mount: SensorMount) -> None:
        """Where the camera and the LiDAR sit (e.g. once TF has told); scans already in the grid stay."""
        if not isinstance(mount, SensorMount):
            raise TypeError(f"mount must be SensorMount, got {type(mount).__name__}")
        self.mount = mount
        self.mapper.mount = mount

    # ---- sensors
    def add_pose(self, stamp_ns: int, pose: Pose2D) -> None:
        """A robot pose (odometry, or TF odom -> base) at ``stamp_ns``."""
        if not isinstance(pose, Pose2D):
            raise TypeError(f"pose must be Pose2D, got {type(pose).__name__}")
        self.poses.add(int(stamp_ns), pose)
        self.counts["poses"] += 1
        self._map_scans()

    def add_scan(self, scan: LaserScan2D) -> None:
        """A LiDAR scan (its ``stamp_ns`` is its time); it goes into the grid once odometry covers it."""
        if not isinstance(scan, LaserScan2D):
            raise TypeError(f"scan must be LaserScan2D, got {type(scan).__name__}")
        self.scans.add(scan)
        self._pending.append(scan)
        self.counts["scans"] += 1
        self._map_scans()

    def flush(self) -> None:
        """Place the scans and the frames' observations still waiting for odometry or a scan (end of a recording)."""
        self._map_scans(final=True)
        self._observe_ready(final=True)

    def _map_scans(self, final: bool = False) -> None:
        last = self.poses.last_stamp_ns
        while self._pending:
            s = self._pending[0]
            covered = last is not None and last >= s.stamp_ns
            if not (covered or final or len(self._pending) > self.max_pending_scans):
                break
            self._pending.pop(0)
            pose = self.poses.at(s.stamp_ns)
            if pose is None:
                self.counts["scans_without_pose"] += 1
                continue
            self.mapper.integrate_scan(s, pose)
            self.counts["scans_mapped"] += 1

    # ---- frames
    def step(self, image_bgr: np.ndarray, stamp_ns: int, scan: LaserScan2D | None = None,
             pose: Pose2D | None = None) -> LoopResult:
        """One camera frame (and, optionally, a scan and the pose at ``stamp_ns`` that came with it).

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
        stamp_ns : int
            The frame's time, on the sensors' clock.
        scan : LaserScan2D, optional
            A scan that arrived with this frame (its own stamp is its time).
        pose : Pose2D, optional
            The robot pose at ``stamp_ns``.
        """
        if pose is not None:
            self.add_pose(stamp_ns, pose)
        if scan is not None:
            self.add_scan(scan)
        index = self._index
        r = self.pipeline.step(image_bgr, int(stamp_ns))
        self._index += 1
        self.counts["frames"] += 1
        if self.mapper.camera is None and (self.hfov_deg is not None or self.focal_px is not None):
            h, w = image_bgr.shape[:2]
            self.mapper.camera = PinholeCamera.from_focal_or_hfov((w, h), self.focal_px, self.hfov_deg)
        described = r.perplexity_frame
        d_stamp = int(r.perplexity.stamp_ns) if (described is not None and r.perplexity is not None) else None
        d_image = None
        if described is not None:
            if described == r.frame_index:
                d_image = image_bgr
            elif self._prev is not None and self._prev[0] == described:
                d_image = self._prev[2]
        self._prev = (int(r.frame_index), int(stamp_ns), image_bgr)
        decision = getattr(r, "decision", None)
        decision = decision if isinstance(decision, str) else None
        out = {"frame_index": index, "stamp_ns": int(stamp_ns), "step": r, "described_index": described,
               "described_stamp_ns": d_stamp, "described_image": d_image, "decision": decision}
        if d_stamp is None:
            return LoopResult(**out)
        dets = getattr(r, "detections", None)
        found_at = getattr(r, "detected_stamp_ns", None)
        if found_at is not None and int(found_at) != d_stamp:
            # the boxes were found on an earlier image (the detector runs beside the loop): placed
            # with that image's pose and scan, not moved to this one by the ego-motion estimate
            early = _Observation(int(found_at), r.detected, FocusPoint(None, 0.0, "none", int(found_at)), None, seek=False)
            at = next((i for i, o in enumerate(self._waiting) if o.stamp_ns > early.stamp_ns), len(self._waiting))
            self._waiting.insert(at, early)
            dets = None
        self._waiting.append(_Observation(d_stamp, dets, r.focus, decision))
        done = self._observe_ready()
        if not done:
            return LoopResult(**out)
        # the frame this step described, or (when the sensors were late) the last one placed now
        last = done[-1]
        return LoopResult(**out, pose=last[0], scan=last[1], located=[lb for d in done for lb in d[2]], goal=last[3])

    def observe(self, stamp_ns: int, detections: Any = None, focus: Any = None, decision: str | None = None) -> list[tuple]:
        """Place what an image taken at ``stamp_ns`` showed, without a pipeline (a simulator's or
        another detector's boxes, an external focus): the same matching and placing as
        :meth:`step`. Returns one ``(pose, scan, located, goal)`` per observation placed now."""
        f = focus if focus is not None else FocusPoint(None, 0.0, "none", int(stamp_ns))
        self._waiting.append(_Observation(int(stamp_ns), detections, f, decision))
        return self._observe_ready()

    def _covered(self, stamp_ns: int) -> bool:
        """Odometry has passed ``stamp_ns``, the scan nearest it has arrived (a scan at or after it,
        or odometry beyond it by the scan tolerance: no nearer scan can come), and odometry has
        passed that scan's stamp too (the scan is placed at the pose of its own time)."""
        last_pose = self.poses.last_stamp_ns
        if last_pose is None or last_pose < stamp_ns:
            return False
        newest_scan = self.scans.newest_stamp_ns
        if not ((newest_scan is not None and newest_scan >= stamp_ns) or last_pose >= stamp_ns + self.scans.tolerance_ns):
            return False
        matched = self.scans.nearest(stamp_ns)
        return matched is None or last_pose >= matched.stamp_ns

    def _observe_ready(self, final: bool = False) -> list[tuple]:
        """Place the waiting observations whose sensors have arrived (all of them when ``final``);
        one ``(pose, scan, located, goal)`` per observation placed."""
        done = []
        while self._waiting:
            o = self._waiting[0]
            late = len(self._waiting) > self.max_waiting
            if not (final or late or (self._covered(o.stamp_ns) and not self.hold_observations)):
                break
            self._waiting.pop(0)
            done.append(self._observe(o))
        return done

    def _observe(self, o: "_Observation") -> tuple:
        p_img = self.poses.at(o.stamp_ns)
        matched = self.scans.nearest(o.stamp_ns)
        self.counts["frames_without_pose"] += p_img is None
        self.counts["frames_without_scan"] += matched is None
        located: list[LocatedBox] = []
        goal = None
        if p_img is not None and matched is not None and self.mapper.camera is not None:
            p_scan = self.poses.at(matched.stamp_ns) or p_img
            # where the camera was at the image's time, in the robot frame of the scan's time
            cam = compose(compose(inverse(p_scan), p_img), self.mount.camera)
            curious = self.map_classes is None or "curious" in self.map_classes
            located = self.mapper.observe(matched, p_scan, self._mapped(o.detections), o.focus if curious else None,
                                          camera_mount=cam, stamp_ns=o.stamp_ns)
            self.counts["sightings"] += sum(lb.sighting is not None for lb in located)
            if self.goals is not None and o.seek:
                target = [lb for lb in located if lb.index == -1]
                if not curious and o.focus.has_focus and not o.focus.label:  # a goal, though not a landmark
                    target = [locate_focus(o.focus, matched, p_scan, self.mapper.camera,
                                           mount=SensorMount(camera=cam, lidar=self.mount.lidar))]
                goal = self._seek(target, o.decision)
        return p_img, matched, located, goal

    def _mapped(self, dets: Any) -> Any:
        if dets is None or self.map_classes is None or not len(dets):
            return dets
        return dets[np.flatnonzero([lb in self.map_classes for lb in dets.labels])]

    def _seek(self, focus: list[LocatedBox], decision: str | None) -> GoalDecision | None:
        robot = self.latest_pose
        if robot is None:
            return None
        target = None
        if decision is None or decision in GOAL_DECISIONS:
            found = [lb for lb in focus if lb.sighting is not None]
            target = found[0].sighting.xy_m if found else None
        grid = self.external_map if self.external_map is not None else (self.grid if self.has_map else None)
        d = self.goals.update(target, robot, grid)
        self.counts["goals_new"] += d.status == "new"
        return d

    def __repr__(self) -> str:
        return (f"RobotLoop({self.pipeline!r}, camera={self.mapper.camera!r}, mount={self.mount!r}, "
                f"resolution_m={self.mapper.resolution_m}, goals={self.goals is not None})")
