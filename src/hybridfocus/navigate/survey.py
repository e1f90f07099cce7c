"""Survey policies for a vehicle with a downward camera: lawnmower, random, curious (L1).

A policy turns the vehicle's pose, the time and (for ``curious``) the latest curious target into
the next waypoint, or ``None`` to hover. Targets come from the focus: :func:`seabed_point`
projects the focus pixel to the seabed with the camera's altitude and focal length.

- :class:`LawnmowerPolicy` follows a pre-planned boustrophedon (:func:`lawnmower_plan`) over
  the area, lanes one camera footprint apart (less an overlap).
- :class:`RandomPolicy` drives to uniformly drawn waypoints in the area, one after another.
- :class:`CuriousPolicy` follows the same plan and leaves it for a target (adaptive sampling):
  it drives there, keeps the target in view for ``dwell_s`` once there (following it when it
  moves: new sightings within ``track_radius_m`` update it; a target the model has learned is
  no longer novel, so the dwell does not wait for sightings), gives up after ``budget_s`` or when
  the target is not seen again within ``lost_s`` on the way, marks the place visited and returns to where it left the
  plan. A new target must score at least ``min_score``, come after the first ``warmup_s`` (the
  score's statistics settle: at a survey's 2 frames/s the channels' running statistics, started
  from a few alike views, accept most of the view for about the first 25 s), stand alone in its
  frame (``isolation`` at least ``min_isolation``: an object is a peak of a cell or two, a new
  terrain patch lifts a broad part of the view) and
  be confirmed: ``confirm_n`` sightings
  within ``confirm_radius_m`` of each other within ``confirm_window_s`` (a curious focus that
  jumps about, as on the edge of a new terrain patch, is not worth a trip; an object is seen at
  one place). Hysteresis: while busy with a target, another one farther than ``track_radius_m``
  takes over only when its score is ``switch_ratio`` times the current one's and at least
  ``min_switch_s`` have passed since the last switch; targets within ``visited_radius_m`` of
  a visited place are ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._rng import check_random_state
from .._validation import check_int, check_nonneg, check_positive
from ..types import Pose2D

__all__ = ["seabed_point", "lawnmower_plan", "Target", "LawnmowerPolicy", "RandomPolicy", "CuriousPolicy", "POLICIES"]


def seabed_point(xy_px: np.ndarray, pose: Pose2D, focal_px: float, altitude_m: float, image_wh: tuple[int, int]) -> np.ndarray:
    """The seabed point (x, y) under image point(s) (x, y) (..., 2) of a camera looking straight
    down from ``altitude_m`` at ``pose``, image up along the heading, principal point at the
    image centre: forward = (H/2 - y) a / f, left = (W/2 - x) a / f."""
    p = np.asarray(xy_px, dtype=np.float64)
    w, h = image_wh
    g = check_positive("altitude_m", altitude_m) / check_positive("focal_px", focal_px)
    fwd = (h / 2.0 - p[..., 1]) * g
    left = (w / 2.0 - p[..., 0]) * g
    return pose.transform_xy(np.stack([fwd, left], axis=-1))


def lawnmower_plan(area_m: tuple[float, float, float, float], spacing_m: float, *, margin_m: float = 0.5) -> np.ndarray:
    """Waypoints (n, 2) of a boustrophedon over ``area_m`` = (x0, y0, x1, y1): lanes along x,
    ``spacing_m`` apart in y, starting at the south-west corner, ``margin_m`` inside the area's
    edges; an area narrower than two margins gets one lane (or lane end) along its middle."""
    check_positive("spacing_m", spacing_m)
    x0, y0, x1, y1 = (float(v) for v in area_m)
    if not (math.isfinite(x0 + y0 + x1 + y1) and x1 > x0 and y1 > y0):
        raise ValueError(f"area_m must be (x0, y0, x1, y1) with x1 > x0 and y1 > y0, got {tuple(area_m)!r}")
    xa, xb = x0 + margin_m, x1 - margin_m
    if xa > xb:
        xa = xb = 0.5 * (x0 + x1)
    ys = np.arange(y0 + margin_m, y1 - margin_m + 1e-9, spacing_m)
    if not ys.size:
        ys = np.array([0.5 * (y0 + y1)])
    pts = []
    for i, y in enumerate(ys):
        a, b = (xa, xb) if i % 2 == 0 else (xb, xa)
        pts += [(a, y), (b, y)]
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2)


@dataclass(frozen=True)
class Target:
    """A curious target on the seabed: position, the focus's score, when it was seen, and its
    isolation: how far the score map's peak stands above every cell two or more cells away from
    it (in the score's units; ``inf`` when unknown)."""

    xy_m: np.ndarray
    score: float
    t_s: float
    isolation: float = math.inf


class _PlanFollower:
    def __init__(self, plan: np.ndarray, reached_m: float) -> None:
        self.plan = np.asarray(plan, dtype=np.float64).reshape(-1, 2)
        if not len(self.plan):
            raise ValueError("the survey plan has no waypoints")
        self.reached_m = check_positive("reached_m", reached_m)
        self.i = 0

    def next(self, pose: Pose2D) -> np.ndarray:
        while self.i < len(self.plan) and math.hypot(*(self.plan[self.i] - (pose.x_m, pose.y_m))) <= self.reached_m:
            self.i += 1
        if self.i >= len(self.plan):  # the plan is done: start it again
            self.i = 0
        return self.plan[self.i]


class LawnmowerPolicy:
    """The pre-planned survey (see the module docstring)."""

    name = "lawnmower"

    def __init__(self, plan: np.ndarray, reached_m: float = 0.4) -> None:
        self._plan = _PlanFollower(plan, reached_m)

    def waypoint(self, t_s: float, pose: Pose2D, target: Target | None = None) -> np.ndarray | None:
        return self._plan.next(pose)


class RandomPolicy:
    """Uniformly drawn waypoints in the area (see the module docstring)."""

    name = "random"

    def __init__(self, area_m: tuple[float, float, float, float], *, margin_m: float = 0.5, reached_m: float = 0.4,
                 random_state: int | np.random.Generator | None = 0) -> None:
        self.area_m = tuple(float(v) for v in area_m)
        self.margin_m = check_nonneg("margin_m", margin_m)
        self.reached_m = check_positive("reached_m", reached_m)
        self.rng_ = check_random_state(random_state)
        self._wp: np.ndarray | None = None

    def waypoint(self, t_s: float, pose: Pose2D, target: Target | None = None) -> np.ndarray | None:
        if self._wp is None or math.hypot(*(self._wp - (pose.x_m, pose.y_m))) <= self.reached_m:
            x0, y0, x1, y1 = self.area_m
            m = self.margin_m
            self._wp = np.array([self.rng_.uniform(x0 + m, x1 - m), self.rng_.uniform(y0 + m, y1 - m)])
        return self._wp


class CuriousPolicy:
    """The survey plan, left for curious targets (see the module docstring).

    Attributes
    ----------
    mode : str
        ``survey``, ``approach`` (driving to the target), ``dwell`` (keeping it in view) or
        ``return`` (back to where the plan was left).
    visits : list of dict
        One record per target dealt with: where, when it started and ended, and why it ended
        (``dwelt``, ``budget``, ``lost``).
    """

    name = "curious"

    def __init__(self, plan: np.ndarray, *, reached_m: float = 0.4, arrive_m: float = 0.4, dwell_s: float = 45.0,
                 budget_s: float = 75.0, lost_s: float = 8.0, track_radius_m: float = 1.2, visited_radius_m: float = 1.5,
                 switch_ratio: float = 1.5, min_switch_s: float = 3.0, min_score: float = 5.0, confirm_n: int = 3,
                 confirm_radius_m: float = 0.5, confirm_window_s: float = 2.5, min_isolation: float = 5.0,
                 warmup_s: float = 30.0, max_off_plan_fraction: float | None = None,
                 area_m: tuple[float, float, float, float] | None = None) -> None:
        self._plan = _PlanFollower(plan, reached_m)
        self.arrive_m = check_positive("arrive_m", arrive_m)
        self.dwell_s = check_nonneg("dwell_s", dwell_s)
        self.budget_s = check_positive("budget_s", budget_s)
        self.lost_s = check_positive("lost_s", lost_s)
        self.track_radius_m = check_positive("track_radius_m", track_radius_m)
        self.visited_radius_m = check_nonneg("visited_radius_m", visited_radius_m)
        self.switch_ratio = check_positive("switch_ratio", switch_ratio)
        self.min_switch_s = check_nonneg("min_switch_s", min_switch_s)
        self.min_score = float(min_score)
        self.min_isolation = float(min_isolation)
        self.warmup_s = check_nonneg("warmup_s", warmup_s)
        self.confirm_n = check_int("confirm_n", confirm_n, minimum=1)
        self.confirm_radius_m = check_nonneg("confirm_radius_m", confirm_radius_m)
        self.confirm_window_s = check_nonneg("confirm_window_s", confirm_window_s)
        if max_off_plan_fraction is not None and not 0.0 < float(max_off_plan_fraction) <= 1.0:
            raise ValueError(f"max_off_plan_fraction must be in (0, 1] or None, got {max_off_plan_fraction}")
        self.max_off_plan_fraction = None if max_off_plan_fraction is None else float(max_off_plan_fraction)
        self.area_m = area_m
        self.off_plan_s = 0.0
        self._t_last: float | None = None
        self._recent: list[Target] = []
        self.mode = "survey"
        self.target: Target | None = None
        self.visits: list[dict] = []
        self._visited: list[np.ndarray] = []
        self._left_at: np.ndarray | None = None
        self._t_start = self._t_arrived = self._t_switch = -math.inf

    def _inside(self, xy: np.ndarray) -> bool:
        if self.area_m is None:
            return True
        x0, y0, x1, y1 = self.area_m
        return x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1

    def _is_visited(self, xy: np.ndarray) -> bool:
        return any(math.hypot(*(xy - v)) <= self.visited_radius_m for v in self._visited)

    def _confirmed(self, new: Target) -> bool:
        """``new`` and enough recent sightings near it (the sightings are kept for the window)."""
        self._recent = [r for r in self._recent if new.t_s - r.t_s <= self.confirm_window_s] + [new]
        near = [r for r in self._recent if math.hypot(*(r.xy_m - new.xy_m)) <= self.confirm_radius_m]
        return len(near) >= self.confirm_n

    def _consider(self, t_s: float, pose: Pose2D, new: Target) -> None:
        if not self._inside(new.xy_m) or self._is_visited(new.xy_m):
            return
        if self.target is not None and math.hypot(*(new.xy_m - self.target.xy_m)) <= self.track_radius_m:
            self.target = Target(new.xy_m, max(new.score, self.target.score), new.t_s)  # the same target, seen again
            return
        if new.score < self.min_score or t_s < self.warmup_s or new.isolation < self.min_isolation or not self._confirmed(new):
            return
        if self.target is None:
            if self.mode in ("survey", "return") and self._within_budget(t_s):
                if self.mode == "survey":
                    self._left_at = np.array([pose.x_m, pose.y_m])
                self.target, self.mode = new, "approach"
                self._t_start = self._t_switch = t_s
            return
        if new.score >= self.switch_ratio * self.target.score and t_s - self._t_switch >= self.min_switch_s:
            self._end(t_s, "switched")
            self.target, self.mode = new, "approach"
            self._t_start = self._t_switch = t_s

    def _within_budget(self, t_s: float) -> bool:
        """Whether the time spent off the plan so far (driving to targets, over them and back)
        leaves room for another visit: no more than ``max_off_plan_fraction`` of the time since the
        warm-up."""
        if self.max_off_plan_fraction is None:
            return True
        return self.off_plan_s <= self.max_off_plan_fraction * max(t_s - self.warmup_s, 0.0)

    def _end(self, t_s: float, why: str) -> None:
        assert self.target is not None
        self._visited.append(np.asarray(self.target.xy_m, dtype=np.float64).copy())
        self.visits.append({"x_m": float(self.target.xy_m[0]), "y_m": float(self.target.xy_m[1]),
                            "start_s": float(self._t_start), "end_s": float(t_s), "why": why})
        self.target = None
        self._t_arrived = -math.inf
        self.mode = "return"

    def waypoint(self, t_s: float, pose: Pose2D, target: Target | None = None) -> np.ndarray | None:
        """The next waypoint (None: hover over the target)."""
        if self._t_last is not None and self.mode != "survey":
            self.off_plan_s += max(t_s - self._t_last, 0.0)
        self._t_last = t_s
        if target is not None:
            self._consider(t_s, pose, target)
        if self.target is not None:
            here = np.array([pose.x_m, pose.y_m])
            near = math.hypot(*(self.target.xy_m - here)) <= self.arrive_m
            if self.mode == "approach" and near:
                self.mode, self._t_arrived = "dwell", t_s
            if self.mode == "dwell" and t_s - self._t_arrived >= self.dwell_s:
                self._end(t_s, "dwelt")
            elif t_s - self._t_start >= self.budget_s:
                self._end(t_s, "budget")
            elif self.mode == "approach" and t_s - self.target.t_s >= self.lost_s:
                self._end(t_s, "lost")  # not seen again on the way: a passing false alarm
            else:
                return None if (self.mode == "dwell" and near) else self.target.xy_m
        if self.mode == "return" and self._left_at is not None:
            if math.hypot(*(self._left_at - (pose.x_m, pose.y_m))) > self._plan.reached_m:
                return self._left_at
            self._left_at = None
        self.mode = "survey"
        return self._plan.next(pose)


#: policy names of ``hybridfocus sim survey --policy``
POLICIES = ("curious", "lawnmower", "random")
