"""Navigation goals toward what is new (L1, numpy only).

A curious target - the map position of the hybrid focus's novel region
(:func:`hybridfocus.mapping.semantic.locate_focus`) - becomes a goal pose for the robot:
``standoff_m`` short of the target on the line from the robot, facing it, so that the camera
sees the target up close instead of driving into it. The goal must lie on a free cell of the
occupancy grid with every cell within ``clearance_m`` not occupied; when the straight-line
standoff point is blocked, points on the standoff circle are tried in order of their angular
distance from it (the side of the target the robot is on first), then at larger standoffs
up to ``max_standoff_m``.

:class:`CuriosityGoals` is the stateful stage: it keeps the current target, re-plans only
when the target moves more than ``replan_m`` (so the robot does not chase jitter), and marks a
target visited once the robot has come within ``reached_m`` of its goal; targets within
``visited_radius_m`` of a visited one get no new goal (they are no longer new to the robot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validation import check_int, check_nonneg, check_positive
from ..mapping.occupancy import CELL_FREE, CELL_OCCUPIED, OccupancyGrid
from ..types import Pose2D

__all__ = ["GoalDecision", "CuriosityGoals", "standoff_goal", "is_clear"]


def is_clear(grid: OccupancyGrid, xy_m: np.ndarray, clearance_m: float, states: np.ndarray | None = None) -> bool:
    """True when the cell at ``xy_m`` is free and no cell within ``clearance_m`` is occupied.

    ``states`` : ``grid.states()``, when the caller tests many points of one grid.
    """
    st = grid.states() if states is None else states
    rc = grid.world_to_cell(np.asarray(xy_m, dtype=np.float64))
    if not grid.contains(rc) or st[rc[0], rc[1]] != CELL_FREE:
        return False
    r = int(math.ceil(clearance_m / grid.resolution_m))
    dr, dc = np.mgrid[-r : r + 1, -r : r + 1]
    near = (dr * dr + dc * dc) * grid.resolution_m**2 <= clearance_m**2 + 1e-12
    cells = np.stack([rc[0] + dr[near], rc[1] + dc[near]], axis=-1)
    inside = grid.contains(cells)
    return not bool((st[cells[inside][:, 0], cells[inside][:, 1]] == CELL_OCCUPIED).any())


def standoff_goal(
    target_xy_m: np.ndarray,
    robot: Pose2D,
    grid: OccupancyGrid,
    *,
    standoff_m: float = 0.5,
    max_standoff_m: float = 1.5,
    clearance_m: float = 0.15,
    n_angles: int = 24,
) -> Pose2D | None:
    """A clear goal pose facing ``target_xy_m`` at ``standoff_m`` (or more) from it.

    Parameters
    ----------
    target_xy_m : ndarray, shape (2,)
        Target in the map frame.
    robot : Pose2D
        Robot pose in the map frame; the first candidate lies on the line from it.
    grid : OccupancyGrid
        Where goals must be free (see :func:`is_clear`).
    standoff_m, max_standoff_m : float
        Smallest and largest distance of the goal from the target; rings every grid cell.
    clearance_m : float
        No occupied cell within this distance of the goal.
    n_angles : int
        Candidate directions per ring.

    Returns
    -------
    Pose2D or None
        The goal (yaw toward the target), or None when no candidate is clear.
    """
    t = np.asarray(target_xy_m, dtype=np.float64).reshape(2)
    away = math.atan2(robot.y_m - t[1], robot.x_m - t[0])
    if math.hypot(robot.x_m - t[0], robot.y_m - t[1]) < 1e-9:
        away = robot.yaw_rad + math.pi
    steps = np.arange(n_angles)
    # 0, +d, -d, +2d, -2d, ...: nearest to the robot's side first
    offsets = ((steps + 1) // 2) * np.where(steps % 2 == 1, 1.0, -1.0) * (2 * math.pi / n_angles)
    states = grid.states()
    ring = standoff_m
    while ring <= max_standoff_m + 1e-9:
        for off in offsets:
            a = away + off
            p = t + ring * np.array([math.cos(a), math.sin(a)])
            if is_clear(grid, p, clearance_m, states):
                return Pose2D(float(p[0]), float(p[1]), math.atan2(t[1] - p[1], t[0] - p[0]))
        ring += grid.resolution_m
    return None


@dataclass(frozen=True)
class GoalDecision:
    """What :meth:`CuriosityGoals.update` decided.

    Attributes
    ----------
    goal : Pose2D or None
        The goal to drive to (the current one when ``status`` is ``keep``).
    status : str
        ``new`` (a new goal), ``keep`` (the target has not moved enough to re-plan),
        ``reached`` (the robot is at the goal; the target is now visited), ``visited`` (the
        target was visited before), ``blocked`` (no clear goal near the target), ``none``
        (no target and no current goal).
    target_xy_m : ndarray or None, shape (2,)
        The target the goal serves.
    """

    goal: Pose2D | None
    status: str
    target_xy_m: np.ndarray | None = field(default=None)


class CuriosityGoals:
    """Turn curious targets into navigation goals (see the module docstring).

    Parameters
    ----------
    standoff_m, max_standoff_m, clearance_m, n_angles
        As :func:`standoff_goal`.
    replan_m : float
        A target that moved less than this keeps the current goal.
    reached_m : float
        The robot within this distance of the goal has reached it.
    visited_radius_m : float
        Targets this close to a visited one get no goal.
    """

    def __init__(self, *, standoff_m: float = 0.5, max_standoff_m: float = 1.5, clearance_m: float = 0.15,
                 n_angles: int = 24, replan_m: float = 0.3, reached_m: float = 0.2, visited_radius_m: float = 0.5) -> None:
        self.standoff_m = check_positive("standoff_m", standoff_m)
        self.max_standoff_m = check_positive("max_standoff_m", max_standoff_m)
        if self.max_standoff_m < self.standoff_m:
            raise ValueError(f"max_standoff_m must be >= standoff_m ({standoff_m}), got {max_standoff_m}")
        self.clearance_m = check_nonneg("clearance_m", clearance_m)
        self.n_angles = check_int("n_angles", n_angles, minimum=1)
        self.replan_m = check_nonneg("replan_m", replan_m)
        self.reached_m = check_positive("reached_m", reached_m)
        self.visited_radius_m = check_nonneg("visited_radius_m", visited_radius_m)
        self.reset()

    def reset(self) -> "CuriosityGoals":
        """Forget the current goal and the visited targets."""
        self.goal_: Pose2D | None = None
        self.target_: np.ndarray | None = None
        self.visited_: list[np.ndarray] = []
        return self

    def abandon(self) -> np.ndarray | None:
        """Give the current goal up (the robot could not get there in time, or found no way): its
        target counts as visited, so it gets no goal again. Returns the target (None without one)."""
        done = self.target_
        if done is not None:
            self.visited_.append(done)
        self.goal_, self.target_ = None, None
        return done

    def _is_visited(self, xy: np.ndarray) -> bool:
        return any(float(np.hypot(*(xy - v))) <= self.visited_radius_m for v in self.visited_)

    def update(self, target_xy_m: np.ndarray | None, robot: Pose2D, grid: OccupancyGrid | None) -> GoalDecision:
        """One step: the latest curious target (None when there is none), the robot pose, the map.

        Parameters
        ----------
        target_xy_m : ndarray, shape (2,), or None
        robot : Pose2D
        grid : OccupancyGrid or None
            None while there is no map yet (no scan with a usable return): a new target is then
            ``blocked``, as no standoff point can be checked for clearance.

        Returns
        -------
        GoalDecision
        """
        if self.goal_ is not None and math.hypot(robot.x_m - self.goal_.x_m, robot.y_m - self.goal_.y_m) <= self.reached_m:
            done = self.target_
            self.visited_.append(done)
            self.goal_, self.target_ = None, None
            return GoalDecision(None, "reached", done)
        if target_xy_m is None:
            if self.goal_ is not None:
                return GoalDecision(self.goal_, "keep", self.target_)
            return GoalDecision(None, "none")
        t = np.asarray(target_xy_m, dtype=np.float64).reshape(2)
        if not np.isfinite(t).all():
            raise ValueError(f"target_xy_m must be finite, got {t}")
        if self._is_visited(t):
            if self.goal_ is not None:
                return GoalDecision(self.goal_, "keep", self.target_)
            return GoalDecision(None, "visited", t)
        if self.goal_ is not None and self.target_ is not None and float(np.hypot(*(t - self.target_))) < self.replan_m:
            return GoalDecision(self.goal_, "keep", self.target_)
        if grid is None:
            return GoalDecision(self.goal_, "blocked", t)
        goal = standoff_goal(t, robot, grid, standoff_m=self.standoff_m, max_standoff_m=self.max_standoff_m,
                             clearance_m=self.clearance_m, n_angles=self.n_angles)
        if goal is None:
            return GoalDecision(self.goal_, "blocked", t)
        self.goal_, self.target_ = goal, t
        return GoalDecision(goal, "new", t)
