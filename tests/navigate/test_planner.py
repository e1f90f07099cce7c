"""plan_path: around obstacles with room to spare, never through them, None when cut off."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus.mapping.occupancy import OccupancyGrid
from hybridfocus.navigate.planner import blocked_cells, plan_path

RES = 0.05


def room(walls=(), pillars=()):
    """A 4 m x 4 m grid (origin 0, 0), free, with occupied boxes (x0, y0, x1, y1) and discs (x, y, r)."""
    n = int(4.0 / RES)
    lo = np.full((n, n), -4.0, np.float32)  # free
    g = OccupancyGrid(lo, RES, (0.0, 0.0))
    xy = g.cell_centre_xy_m(*np.indices((n, n)))
    for x0, y0, x1, y1 in walls:
        lo[(xy[..., 0] >= x0) & (xy[..., 0] <= x1) & (xy[..., 1] >= y0) & (xy[..., 1] <= y1)] = 4.0
    for x, y, r in pillars:
        lo[np.hypot(xy[..., 0] - x, xy[..., 1] - y) <= r] = 4.0
    return g


def densify(start, pts, step=0.01):
    out, a = [], np.asarray(start, float)
    for b in pts:
        n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)))
        out.append(np.linspace(a, b, n))
        a = b
    return np.concatenate(out)


def min_distance_to_occupied(g, path_xy):
    _, d_m = blocked_cells(g, 0.0)
    rc = g.world_to_cell(path_xy)
    return float(d_m[rc[:, 0], rc[:, 1]].min())


def test_a_free_room_gives_the_straight_line():
    g = room()
    p = plan_path(g, np.array([0.5, 0.5]), np.array([3.5, 3.0]))
    assert p is not None and len(p) == 1 and np.allclose(p[-1], [3.5, 3.0])


def test_a_pillar_in_the_way_is_passed_with_room():
    g = room(pillars=[(2.0, 2.0, 0.3)])
    start, goal = np.array([0.5, 2.0]), np.array([3.5, 2.0])
    p = plan_path(g, start, goal, robot_radius_m=0.18, clearance_m=0.35)
    assert p is not None and len(p) >= 2 and np.allclose(p[-1], goal)
    assert min_distance_to_occupied(g, densify(start, p)) > 0.18
    length = np.hypot(*np.diff(np.vstack([start, p]), axis=0).T).sum()
    assert length < 3.0 * 1.25  # a detour around the pillar, not around the room


def test_a_wall_with_a_door_is_crossed_through_the_door_and_a_closed_wall_is_not():
    door = room(walls=[(1.9, 0.0, 2.1, 2.8)])  # the door: y in (2.8, 4.0)
    start, goal = np.array([0.5, 0.5]), np.array([3.5, 0.5])
    p = plan_path(door, start, goal)
    assert p is not None and (p[:, 1] > 2.8).any()
    assert min_distance_to_occupied(door, densify(start, p)) > 0.18
    closed = room(walls=[(1.9, 0.0, 2.1, 4.0)])
    assert plan_path(closed, start, goal) is None
    assert plan_path(door, start, np.array([2.0, 1.0])) is None  # the goal inside the wall
    assert plan_path(door, start, np.array([9.0, 1.0])) is None  # outside the grid


@settings(max_examples=25, deadline=None)
@given(st.floats(0.6, 3.4), st.floats(0.6, 3.4), st.floats(0.6, 3.4), st.floats(0.6, 3.4))
def test_paths_never_come_closer_than_the_robot_radius(px, py, gx, gy):
    g = room(pillars=[(2.0, 2.0, 0.35), (1.0, 3.0, 0.2)], walls=[(3.0, 1.0, 3.2, 1.6)])
    start, goal = np.array([px, py]), np.array([gx, gy])
    blocked, _ = blocked_cells(g, 0.18)
    for a in (start, goal):
        rc = g.world_to_cell(a)
        if blocked[rc[0], rc[1]]:
            return
    p = plan_path(g, start, goal)
    assert p is not None and np.allclose(p[-1], goal)
    assert min_distance_to_occupied(g, densify(start, p)) > 0.18 - RES


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="robot_radius_m"):
        plan_path(room(), np.zeros(2), np.ones(2), robot_radius_m=0.0)
