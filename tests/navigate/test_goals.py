"""Navigation goals: standoff geometry, obstacle avoidance, hysteresis and visited targets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus.mapping import OccupancyGrid
from hybridfocus.navigate import CuriosityGoals, is_clear, standoff_goal
from hybridfocus.types import Pose2D

RES = 0.05


def grid(free=True, size_m=10.0):
    n = int(size_m / RES)
    return OccupancyGrid(np.full((n, n), -2.0 if free else 0.0, np.float32), RES, (-size_m / 2, -size_m / 2))


def occupy(g, x0, y0, x1, y1, value=2.0):
    """Set the cells of the map-frame box [x0, x1] x [y0, y1]."""
    (r0, c0), (r1, c1) = g.world_to_cell(np.array([[x0, y0], [x1, y1]]))
    g.log_odds[r0 : r1 + 1, c0 : c1 + 1] = value


def test_goal_faces_the_target_at_the_standoff():
    goal = standoff_goal(np.array([3.0, 0.0]), Pose2D(0.0, 0.0, 1.0), grid(), standoff_m=0.5)
    assert (goal.x_m, goal.y_m) == pytest.approx((2.5, 0.0))
    assert goal.yaw_rad == pytest.approx(0.0)


@settings(max_examples=40, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3), st.floats(0.3, 1.0))
def test_free_space_goal_is_on_the_robots_side(rx, ry, tx, ty, standoff):
    t = np.array([tx, ty])
    robot = Pose2D(rx, ry, 0.0)
    goal = standoff_goal(t, robot, grid(), standoff_m=standoff, clearance_m=0.1)
    g = np.array([goal.x_m, goal.y_m])
    assert np.hypot(*(g - t)) == pytest.approx(standoff, abs=1e-9)
    facing = np.array([math.cos(goal.yaw_rad), math.sin(goal.yaw_rad)])
    assert facing @ (t - g) == pytest.approx(standoff, abs=1e-9)  # yaw points at the target
    if np.hypot(rx - tx, ry - ty) > 1e-6:
        to_robot = np.array([rx, ry]) - t
        assert (g - t) @ to_robot / np.linalg.norm(to_robot) == pytest.approx(standoff, abs=1e-6)


def test_blocked_line_goes_round_the_obstacle():
    g = grid()
    occupy(g, 2.2, -0.4, 2.7, 0.4)  # a box right where the straight-line goal would be
    t = np.array([3.0, 0.0])
    goal = standoff_goal(t, Pose2D(0.0, 0.0, 0.0), g, standoff_m=0.5, clearance_m=0.15, n_angles=24)
    p = np.array([goal.x_m, goal.y_m])
    assert is_clear(g, p, 0.15) and not is_clear(g, np.array([2.5, 0.0]), 0.15)
    assert np.hypot(*(p - t)) == pytest.approx(0.5)
    # the first clear direction in the search order: nothing nearer to the robot's side is clear
    ang = math.atan2(p[1] - t[1], p[0] - t[0])
    dev = abs(math.remainder(ang - math.pi, 2 * math.pi))
    for k in range(24):
        a = math.pi + k * 2 * math.pi / 24
        if abs(math.remainder(a - math.pi, 2 * math.pi)) < dev - 1e-9:
            assert not is_clear(g, t + 0.5 * np.array([math.cos(a), math.sin(a)]), 0.15)


def test_unknown_and_walled_in_targets_get_no_goal():
    assert standoff_goal(np.array([1.0, 1.0]), Pose2D(0, 0, 0), grid(free=False)) is None
    g = grid()
    occupy(g, 1.0, -1.0, 3.0, 1.0)  # the target sits inside a 2 m occupied block
    assert standoff_goal(np.array([2.0, 0.0]), Pose2D(0, 0, 0), g, standoff_m=0.5, max_standoff_m=0.8) is None
    # with a larger standoff the goal is found outside the block
    goal = standoff_goal(np.array([2.0, 0.0]), Pose2D(0, 0, 0), g, standoff_m=0.5, max_standoff_m=1.5, clearance_m=0.1)
    assert goal is not None and goal.x_m < 1.0 - 0.1 + 1e-9


def test_goals_keep_replan_reach_and_remember():
    g = grid()
    goals = CuriosityGoals(standoff_m=0.5, replan_m=0.3, reached_m=0.2, visited_radius_m=0.5)
    robot = Pose2D(0.0, 0.0, 0.0)
    assert goals.update(None, robot, g).status == "none"
    d = goals.update(np.array([3.0, 0.0]), robot, g)
    assert d.status == "new" and (d.goal.x_m, d.goal.y_m) == pytest.approx((2.5, 0.0))
    assert goals.update(np.array([3.1, 0.05]), robot, g).status == "keep"  # jitter: no re-plan
    assert goals.update(None, robot, g).goal is d.goal  # target lost for a frame: keep going
    d2 = goals.update(np.array([3.0, 1.0]), robot, g)
    assert d2.status == "new" and d2.goal is not d.goal
    at_goal = Pose2D(d2.goal.x_m + 0.1, d2.goal.y_m, 0.0)
    r = goals.update(np.array([3.0, 1.0]), at_goal, g)
    assert r.status == "reached" and r.goal is None
    assert goals.update(np.array([3.2, 1.1]), at_goal, g).status == "visited"  # not new any more
    assert goals.update(np.array([-2.0, -2.0]), at_goal, g).status == "new"
    g_blocked = grid()
    occupy(g_blocked, -4.9, -4.9, 4.9, 4.9)
    assert goals.reset().update(np.array([1.0, 1.0]), robot, g_blocked).status == "blocked"


def test_without_a_map_a_new_target_is_blocked_and_a_goal_is_kept():
    goals = CuriosityGoals(standoff_m=0.5)
    robot = Pose2D(0.0, 0.0, 0.0)
    assert goals.update(np.array([3.0, 0.0]), robot, None).status == "blocked"
    d = goals.update(np.array([3.0, 0.0]), robot, grid())
    assert d.status == "new"
    assert goals.update(np.array([3.0, 2.0]), robot, None).goal is d.goal  # no map for a new one: the old goal stays


def test_bad_parameters_and_targets():
    with pytest.raises(ValueError, match="max_standoff_m"):
        CuriosityGoals(standoff_m=1.0, max_standoff_m=0.5)
    with pytest.raises(ValueError, match="reached_m"):
        CuriosityGoals(reached_m=0.0)
    with pytest.raises(ValueError, match="target_xy_m must be finite"):
        CuriosityGoals().update(np.array([np.nan, 0.0]), Pose2D(0, 0, 0), grid())
