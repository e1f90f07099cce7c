"""The TurtleBot room in closed loop (L2): world -> camera + LiDAR -> robot loop -> goals -> robot.

:class:`RoomRun` places a new object in the simulated TurtleBot3 room
(:func:`~hybridfocus.sim.turtlebot.default_world`: nine pillars, four COCO objects) - a cylinder
wrapped in a stained-tissue photo, a pattern no COCO class has - and steps the world at
``dt_s``. Each frame it renders the camera and the LDS-01 scan at the robot's pose and hands
image, scan and odometry to the real :class:`~hybridfocus.robot.RobotLoop` (the pipeline the
caller gives: the hybrid focus with the shipped detector by default in the CLI), whose goals
(:class:`~hybridfocus.navigate.CuriosityGoals`) drive the robot:

- ``patrol``: the pre-planned tour, a loop around the pillars with a look around (a full turn
  in place) at each corner;
- ``curious``: the same tour, but a new goal sends the robot there along a path planned on the
  robot's own occupancy grid (:func:`~hybridfocus.navigate.planner.plan_path`); at the goal it
  looks at the target for ``dwell_s``, then resumes the tour at the corner it left for. A goal
  not reached within ``approach_budget_s`` (or with no path) is given up and not chased again.

The robot is a unicycle (0.2 m/s, 0.6 rad/s, :class:`~hybridfocus.sim.seabed.Unicycle`) with a
``robot_radius_m`` footprint; a move that would touch a pillar, an object or a wall is refused
(counted in the metrics: the planner should make that never happen). :class:`RoomMetrics`
says whether and when the robot reached the new object (the robot's centre within ``standoff_m``
of its surface, give or take ``reach_slack_m`` for the goal tolerance and the target's placement
error), how many goals it got and where they were, and whether the semantic map holds a
curious landmark at the object.

No I/O here: :meth:`RoomRun.run` yields a :class:`RoomStep` per frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from .._validation import check_positive
from ..mapping.landmarks import CURIOUS_LABEL
from ..navigate import CuriosityGoals
from ..navigate.planner import plan_path
from ..robot import RobotLoop
from ..types import Pose2D
from .seabed import Unicycle
from .turtlebot import Lds01Model, SimObject, TurtleBotSim, TurtleBotWorld, default_world

__all__ = ["RoomRun", "RoomStep", "RoomMetrics", "ROOM_POLICIES", "NEW_OBJECT_SPOTS", "PATROL_CORNERS", "room_world", "PIPELINE_KWARGS",
           "NewObjectPlacementError"]

#: pipeline options the room's runs use on top of the defaults. The change channel
#: (:mod:`hybridfocus.focus.change`) is off: it needs the image motion between frames to be one
#: shift (a downward or a fixed camera), and a forward camera on a robot that turns and drives
#: sees parallax and rotation instead; with it on, ``bench/room.py`` gave 93-126 goals per
#: 300 s run (about 33 without) and the new object was reached in 3 of 5 seeds. For the same
#: reason the frames of a turn are not set aside as unregistered (``min_motion_confidence``: a
#: downward camera's turn on the spot); the room's robot looks around by turning at its corners.
PIPELINE_KWARGS: dict = {"change": False, "min_motion_confidence": None}

ROOM_POLICIES = ("curious", "patrol")
#: the tour: a loop around the pillars at 1.75 m (the simulator's default drive)
PATROL_CORNERS = np.array([[1.75, -1.75], [1.75, 1.75], [-1.75, 1.75], [-1.75, -1.75]])
#: where the new object stands, per seed: at least 1 m from the tour (the patrol never comes within
#: reach of it by chance), in view from it, clear of the other objects; the last among the pillars
NEW_OBJECT_SPOTS = ((2.7, -2.3), (-2.7, 2.3), (2.7, 2.2), (-2.8, -1.8), (0.55, -0.55), (2.8, -1.0))
NEW_OBJECT_NAME = "new_0"
#: where the robot starts (x, y) m, facing +x
ROBOT_START_XY_M = (0.55, -1.75)


class NewObjectPlacementError(ValueError):
    """The new object's spot (``new_xy_m``) cannot hold it: on the robot's start or inside another object."""


def room_world(new_xy_m: tuple[float, float] | None) -> TurtleBotWorld:
    """The default room with the new object at ``new_xy_m`` (None: the room as it was)."""
    w = default_world()
    if new_xy_m is None:
        return w
    new = SimObject(NEW_OBJECT_NAME, "unknown", float(new_xy_m[0]), float(new_xy_m[1]), 0.22, 0.5, texture="stained")
    return TurtleBotWorld(w.objects + (new,), w.walls_m)


@dataclass
class RoomMetrics:
    """What a run measured; :meth:`to_dict` for metrics.json."""

    dt_s: float
    new_xy_m: tuple[float, float]
    new_radius_m: float
    n_frames: int = 0
    closest_m: float = math.inf
    reached_t_s: float | None = None
    in_view_frames: int = 0
    goals: list[dict] = field(default_factory=list)
    visits: int = 0
    abandoned: int = 0
    refused_moves: int = 0
    path_length_m: float = 0.0
    curious_landmark_error_m: float | None = None

    def to_dict(self, standoff_m: float, slack_m: float) -> dict[str, Any]:
        near = [g for g in self.goals if g["target_to_new_m"] <= 0.5]
        return {
            "frames": self.n_frames, "duration_s": round(self.n_frames * self.dt_s, 3),
            "new_object_xy_m": list(self.new_xy_m),
            "reached_new_object": self.reached_t_s is not None,
            "reached_t_s": self.reached_t_s,
            "closest_to_new_object_m": round(self.closest_m, 3),  # robot centre to the object's surface
            "reach_distance_m": standoff_m + slack_m,
            "new_object_in_view_s": round(self.in_view_frames * self.dt_s, 3),
            "goals_given": len(self.goals), "goals_at_new_object": len(near),
            "first_goal_at_new_object_t_s": near[0]["t_s"] if near else None,
            "goals": self.goals, "visits": self.visits, "abandoned": self.abandoned,
            "refused_moves": self.refused_moves, "path_length_m": round(self.path_length_m, 3),
            "curious_landmark_at_new_object": self.curious_landmark_error_m is not None and self.curious_landmark_error_m <= 0.5,
            "curious_landmark_error_m": self.curious_landmark_error_m,
        }


@dataclass(frozen=True, eq=False)
class RoomStep:
    """One frame: time, the robot's pose, the rendered frame, the loop's result, the mode
    (``patrol``, ``look``, ``approach``, ``dwell``) and the path being followed."""

    index: int
    t_s: float
    pose: Pose2D
    frame: Any
    result: Any
    mode: str
    path: np.ndarray | None


class RoomRun:
    """The TurtleBot room in closed loop (see the module docstring).

    Parameters
    ----------
    policy : {"curious", "patrol"}
    pipeline : object
        ``step(image_bgr, stamp_ns)``: the perception pipeline (hybrid or bottom-up).
    seed : int
        LiDAR noise; with ``new_xy_m`` None also the new object's spot (:data:`NEW_OBJECT_SPOTS`).
    new_xy_m : (float, float), optional
    duration_s, dt_s : float
        Simulated seconds and the frame period (0.2 s: the LDS-01's 5 Hz).
    standoff_m : float
        How far short of a target the goal is.
    approach_budget_s, dwell_s : float
    robot_radius_m : float
    reach_slack_m : float
        The new object counts as reached with the robot's centre within ``standoff_m`` + this of
        its surface.
    """

    def __init__(self, policy: str, pipeline: Any, *, seed: int = 0, new_xy_m: tuple[float, float] | None = None,
                 duration_s: float = 300.0, dt_s: float = 0.2, standoff_m: float = 0.5, approach_budget_s: float = 45.0,
                 dwell_s: float = 2.0, robot_radius_m: float = 0.18, reach_slack_m: float = 0.15) -> None:
        if policy not in ROOM_POLICIES:
            raise ValueError(f"policy must be one of {list(ROOM_POLICIES)}, got {policy!r}")
        self.policy = policy
        self.seed = int(seed)
        spot = NEW_OBJECT_SPOTS[self.seed % len(NEW_OBJECT_SPOTS)] if new_xy_m is None else tuple(float(v) for v in new_xy_m)
        self.world = room_world(spot)
        self.new = self.world.objects[-1]
        self.sim = TurtleBotSim(self.world, lidar=Lds01Model(), random_state=self.seed)
        self.duration_s = check_positive("duration_s", duration_s)
        self.dt_s = check_positive("dt_s", dt_s)
        self.standoff_m = check_positive("standoff_m", standoff_m)
        self.approach_budget_s = check_positive("approach_budget_s", approach_budget_s)
        self.dwell_s = float(dwell_s)
        self.robot_radius_m = check_positive("robot_radius_m", robot_radius_m)
        self.reach_slack_m = float(reach_slack_m)
        goals = CuriosityGoals(standoff_m=standoff_m, max_standoff_m=max(1.5, 3 * standoff_m), reached_m=0.1,
                               clearance_m=robot_radius_m + 0.05) if policy == "curious" else False
        self.loop = RobotLoop(pipeline, camera=self.sim.camera, mount=self.sim.mount, goals=goals)
        x0, y0, x1, y1 = self._room_bounds()
        self.robot = Unicycle(Pose2D(*ROBOT_START_XY_M, 0.0), max_speed_m_s=0.2, max_turn_rad_s=0.6, bounds_m=(x0, y0, x1, y1))
        self._check_spot(spot)
        self.metrics = RoomMetrics(self.dt_s, (self.new.x_m, self.new.y_m), self.new.radius_m)

    def _check_spot(self, spot: tuple[float, float]) -> None:
        """The new object must stand clear of the robot's start and of the room's other objects."""
        c = self.world.circles
        new_r = float(c[-1, 2])
        start_gap = math.hypot(spot[0] - ROBOT_START_XY_M[0], spot[1] - ROBOT_START_XY_M[1]) - new_r
        if not start_gap >= self.robot_radius_m + 0.05:
            raise NewObjectPlacementError(f"new_xy_m {spot} puts the new object (radius {new_r} m) on the robot's start at "
                             f"{ROBOT_START_XY_M}: keep its centre at least {new_r + self.robot_radius_m + 0.05:.2f} m from there")
        gap = np.hypot(c[:-1, 0] - spot[0], c[:-1, 1] - spot[1]) - c[:-1, 2] - new_r
        if (gap < 0).any():
            k = int(np.argmin(gap))
            raise NewObjectPlacementError(f"new_xy_m {spot} puts the new object inside {self.world.objects[k].name!r} at "
                             f"({c[k, 0]:.2f}, {c[k, 1]:.2f}), radius {c[k, 2]:.2f} m: choose a free spot")

    def _room_bounds(self) -> tuple[float, float, float, float]:
        w = self.world.walls_m
        r = self.robot_radius_m
        return (float(w[:, [0, 2]].min()) + r, float(w[:, [1, 3]].min()) + r, float(w[:, [0, 2]].max()) - r,
                float(w[:, [1, 3]].max()) - r)

    def _collides(self, p: Pose2D) -> bool:
        c = self.world.circles
        gap = np.hypot(c[:, 0] - p.x_m, c[:, 1] - p.y_m) - c[:, 2]
        return bool((gap < self.robot_radius_m).any())

    def _move(self, waypoint: np.ndarray | None, turn_rad_s: float | None = None) -> None:
        before = self.robot.pose
        if turn_rad_s is not None:  # turn in place
            self.robot.pose = Pose2D(before.x_m, before.y_m, math.remainder(before.yaw_rad + turn_rad_s * self.dt_s, 2 * math.pi))
            return
        err = math.remainder(math.atan2(float(waypoint[1]) - before.y_m, float(waypoint[0]) - before.x_m) - before.yaw_rad,
                             2 * math.pi) if waypoint is not None else 0.0
        if abs(err) > 0.5:  # turn on the spot first: driving while turning cuts the planned path's corners
            self._move(None, turn_rad_s=math.copysign(min(0.6, abs(err) / self.dt_s), err))
            return
        length = self.robot.path_length_m
        after = self.robot.step(waypoint, self.dt_s)
        if self._collides(after) and not self._collides(before):
            self.robot.pose, self.robot.path_length_m = Pose2D(before.x_m, before.y_m, after.yaw_rad), length
            self.metrics.refused_moves += 1

    def run(self) -> Iterator[RoomStep]:
        """Step the world for ``duration_s``; one :class:`RoomStep` per frame."""
        n = int(round(self.duration_s / self.dt_s))
        corner = 0
        mode, look_left = "patrol", 0.0
        path: np.ndarray | None = None
        leg: np.ndarray | None = None  # the patrol's path to its next corner
        t_mode = 0.0
        new_i = len(self.world.objects) - 1
        for i in range(n):
            t = i * self.dt_s
            stamp = 1_000_000_000 + int(round(t * 1e9))
            f = self.sim.frame(self.robot.pose, stamp, i)
            r = self.loop.step(f.image, stamp, scan=f.scan, pose=f.pose)
            self._record(f, t, new_i, r)
            d = r.goal
            if self.policy == "curious" and d is not None:
                if d.status == "new" and d.goal is not None and mode in ("patrol", "look", "approach"):
                    planned = plan_path(self.loop.grid, np.array([f.pose.x_m, f.pose.y_m]), np.array([d.goal.x_m, d.goal.y_m]),
                                        robot_radius_m=self.robot_radius_m)
                    if planned is None:
                        self.loop.goals.abandon()
                        self.metrics.abandoned += 1
                    else:
                        path, mode, t_mode = planned, "approach", t
                elif d.status == "reached" and mode == "approach":
                    mode, t_mode, path = "dwell", t, None
                    self.metrics.visits += 1
            if mode == "approach" and t - t_mode > self.approach_budget_s:
                self.loop.goals.abandon()
                self.metrics.abandoned += 1
                mode, path = "patrol", None
            # ---- act
            if mode != "patrol":
                leg = None
            if mode == "approach" and path is not None:
                p = self.robot.pose
                while len(path) > 1 and math.hypot(path[0][0] - p.x_m, path[0][1] - p.y_m) < 0.1:
                    path = path[1:]
                last = len(path) == 1 and math.hypot(path[0][0] - p.x_m, path[0][1] - p.y_m) < 0.05
                goal = self.loop.goals.goal_
                if last and goal is not None:  # at the goal: face the target
                    err = math.remainder(goal.yaw_rad - p.yaw_rad, 2 * math.pi)
                    self._move(None, turn_rad_s=max(-0.6, min(0.6, 2.0 * err)))
                else:
                    self._move(path[0])
            elif mode == "dwell":
                if t - t_mode >= self.dwell_s:
                    mode = "patrol"
            elif mode == "look":
                self._move(None, turn_rad_s=0.6)
                look_left -= 0.6 * self.dt_s
                if look_left <= 0:
                    mode = "patrol"
                    corner = (corner + 1) % len(PATROL_CORNERS)
            else:  # patrol: along the tour; a full turn at each corner
                target = PATROL_CORNERS[corner]
                p = self.robot.pose
                if math.hypot(target[0] - p.x_m, target[1] - p.y_m) < 0.1:
                    mode, look_left, leg = "look", 2 * math.pi, None
                else:
                    if leg is None or i % 5 == 0:  # the map grows as the robot goes: replan the leg now and then
                        leg = plan_path(self.loop.grid, np.array([p.x_m, p.y_m]), target, robot_radius_m=self.robot_radius_m)
                    while leg is not None and len(leg) > 1 and math.hypot(leg[0][0] - p.x_m, leg[0][1] - p.y_m) < 0.1:
                        leg = leg[1:]
                    self._move(target if leg is None else leg[0])
            self.metrics.path_length_m = self.robot.path_length_m
            yield RoomStep(i, t, f.pose, f, r, mode, path)
        self.loop.flush()
        cur = [lm for lm in self.loop.landmarks if lm.label == CURIOUS_LABEL]
        if cur:
            self.metrics.curious_landmark_error_m = round(min(
                float(np.hypot(*(np.asarray(lm.mean_xy_m) - np.array(self.metrics.new_xy_m)))) for lm in cur), 3)

    def _record(self, f: Any, t: float, new_i: int, r: Any) -> None:
        m = self.metrics
        m.n_frames += 1
        gap = math.hypot(f.pose.x_m - self.new.x_m, f.pose.y_m - self.new.y_m) - self.new.radius_m
        m.closest_m = min(m.closest_m, gap)
        if m.reached_t_s is None and gap <= self.standoff_m + self.reach_slack_m:
            m.reached_t_s = round(t, 3)
        oi = np.asarray(f.object_index)
        m.in_view_frames += int(bool(np.any((oi == new_i) & (np.asarray(f.visible_fraction) >= 0.3))))
        d = r.goal
        if d is not None and d.status == "new" and d.target_xy_m is not None:
            tx, ty = (float(v) for v in d.target_xy_m)
            m.goals.append({"t_s": round(t, 3), "target_xy_m": [round(tx, 3), round(ty, 3)],
                            "target_to_new_m": round(math.hypot(tx - self.new.x_m, ty - self.new.y_m), 3)})
