"""Log-odds occupancy grid: ray casting, growth, invalid input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hybridfocus.mapping import CELL_FREE, CELL_OCCUPIED, CELL_UNKNOWN, OccupancyGrid, OccupancyMapper
from hybridfocus.types import LaserScan2D, Pose2D


def _room_scan(pose: Pose2D, half=2.0, n=360, stamp=0):
    """Exact scan of a square room [-half, half]^2 from ``pose``."""
    ang = np.arange(n) * 2 * math.pi / n
    a = ang + pose.yaw_rad
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (half - pose.x_m) / c, np.where(c < 0, (-half - pose.x_m) / c, np.inf))
        ty = np.where(s > 0, (half - pose.y_m) / s, np.where(s < 0, (-half - pose.y_m) / s, np.inf))
    return LaserScan2D(np.minimum(tx, ty).astype(np.float32), 0.0, 2 * math.pi / n, 0.05, 10.0, stamp)


def test_single_scan_free_occupied_unknown():
    pose = Pose2D(0.3, -0.2, 0.4)
    scan = _room_scan(pose)
    g = OccupancyMapper(0.05).update(scan, pose).grid
    a = scan.angles_rad + pose.yaw_rad
    r = scan.ranges_m.astype(float)
    ends = np.stack([pose.x_m + r * np.cos(a), pose.y_m + r * np.sin(a)], 1)
    assert np.all(g.state_at(ends) == CELL_OCCUPIED)
    for f in (0.1, 0.5, 0.9):
        pts = np.stack([pose.x_m + f * (r - 0.1) * np.cos(a), pose.y_m + f * (r - 0.1) * np.sin(a)], 1)
        assert np.all(g.state_at(pts) == CELL_FREE)
    assert g.state_at(np.array([[3.0, 3.0]]))[0] == CELL_UNKNOWN  # behind the wall
    assert g.state_at(np.array([[50.0, 0.0]]))[0] == CELL_UNKNOWN  # outside the grid


def test_grid_grows_and_keeps_content():
    m = OccupancyMapper(0.1, initial_half_size_m=1.0, grow_block_m=1.0)
    m.update(_room_scan(Pose2D(0, 0, 0)), Pose2D(0, 0, 0))
    g1 = m.grid
    probe = np.array([[2.0, 0.0], [0.0, 0.0]])
    s1 = g1.state_at(probe)
    far = Pose2D(10.0, 5.0, 0.0)
    scan = LaserScan2D(np.full(36, 3.0, np.float32), 0.0, 2 * math.pi / 36, 0.1, 5.0, 1)
    m.update(scan, far)
    g2 = m.grid
    assert g2.shape[0] > g1.shape[0] and g2.shape[1] > g1.shape[1]
    x0, x1, y0, y1 = g2.extent_xy_m
    assert x1 >= 13.0 and y1 >= 8.0 and x0 <= -2.0
    np.testing.assert_array_equal(g2.state_at(probe)[1], s1[1])
    assert g2.state_at(np.array([[13.0, 5.0]]))[0] == CELL_OCCUPIED


def test_invalid_returns_are_skipped_or_cleared():
    bad = LaserScan2D(np.array([np.nan, np.inf, 0.0, 20.0] * 9, np.float32), 0.0, 2 * math.pi / 36, 0.1, 5.0)
    m = OccupancyMapper(0.1)
    m.update(bad, Pose2D(0, 0, 0))  # no valid return: nothing to integrate, no error
    with pytest.raises(ValueError, match="empty"):
        _ = m.grid
    m2 = OccupancyMapper(0.1, clear_max_range=True).update(bad, Pose2D(0, 0, 0))
    g = m2.grid
    assert np.count_nonzero(g.states() == CELL_OCCUPIED) == 0
    a1, a2, a3 = (math.radians(d) for d in (10, 20, 30))
    # beam 1 (inf) and beam 3 (over range) clear to range_max; NaN (beam 0) and 0 (beam 2, "no echo") do not
    assert g.state_at(np.array([[4.5 * math.cos(a1), 4.5 * math.sin(a1)]]))[0] == CELL_FREE
    assert g.state_at(np.array([[4.5 * math.cos(a3), 4.5 * math.sin(a3)]]))[0] == CELL_FREE
    assert g.state_at(np.array([[4.5, 0.0]]))[0] == CELL_UNKNOWN
    assert g.state_at(np.array([[4.5 * math.cos(a2), 4.5 * math.sin(a2)]]))[0] == CELL_UNKNOWN


def test_out_of_order_scans_raise():
    m = OccupancyMapper(0.1)
    m.update(_room_scan(Pose2D(0, 0, 0), stamp=10), Pose2D(0, 0, 0))
    with pytest.raises(ValueError, match="time order"):
        m.update(_room_scan(Pose2D(0, 0, 0), stamp=5), Pose2D(0, 0, 0))
    with pytest.raises(TypeError, match="LaserScan2D"):
        m.update(np.zeros(360), Pose2D(0, 0, 0))
    with pytest.raises(ValueError, match="one pose per scan"):
        OccupancyMapper().build([_room_scan(Pose2D(0, 0, 0))], [])


def test_grid_container_validation_and_helpers():
    g = OccupancyGrid(np.zeros((4, 6), np.float32), 0.5, (-1.0, -1.0))
    assert g.extent_xy_m == (-1.0, 2.0, -1.0, 1.0)
    np.testing.assert_array_equal(g.world_to_cell(np.array([[-1.0, -1.0], [1.99, 0.99]])), [[0, 0], [3, 5]])
    np.testing.assert_allclose(g.cell_centre_xy_m(0, 0), [-0.75, -0.75])
    assert np.all(g.states() == CELL_UNKNOWN)
    with pytest.raises(ValueError, match="free_threshold"):
        OccupancyGrid(np.zeros((2, 2)), 0.1, free_threshold=0.6)
    with pytest.raises(ValueError, match="resolution_m"):
        OccupancyGrid(np.zeros((2, 2)), 0.0)
    lo = np.zeros((10, 10), np.float32)
    lo[3:5, 6] = 2.0
    c = OccupancyGrid(lo, 0.1, (0.0, 0.0)).cropped(0.0)
    assert c.shape == (2, 1) and c.origin_xy_m == pytest.approx((0.6, 0.3))


@settings(max_examples=40, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(0, 2 * math.pi), st.floats(0.3, 4.0))
@example(-0.06925393012388259, 0.25, 5.608140514900464, 3.0)  # a ray that clips cell corners
def test_ray_marks_every_crossed_cell(x, y, angle, rng):
    """Amanatides-Woo traversal marks exactly the cells the ray crosses: free, the end occupied.

    Oracle: the ray's parameters where it meets a grid line, sorted; the cell at the midpoint
    of each piece between consecutive crossings is a crossed cell (sampling the ray densely
    misses cells it only clips at a corner).
    """
    x, y, angle = x + 0.01234, y - 0.00731, angle + 0.0317  # keep off exact cell boundaries
    rng = float(np.float32(rng)) + 1e-4
    scan = LaserScan2D(np.array([rng], np.float32), angle, 1.0, 0.0, 10.0)
    rng = float(scan.ranges_m[0])
    m = OccupancyMapper(0.1, initial_half_size_m=5.0, hit_depth_m=0.0)
    g = m.update(scan, Pose2D(x, y, 0.0)).grid
    res, (ox, oy) = g.resolution_m, g.origin_xy_m
    d = np.array([math.cos(angle), math.sin(angle)])
    cuts = [0.0, rng]
    for p0, o, dk in ((x, ox, d[0]), (y, oy, d[1])):
        if abs(dk) > 1e-12:
            a, b = sorted(((p0 - o) / res, (p0 + rng * dk - o) / res))
            lines = np.arange(math.ceil(a), math.floor(b) + 1) * res + o
            cuts.extend((lines - p0) / dk)
    t = np.unique(np.clip(cuts, 0.0, rng))
    mid = (t[:-1] + t[1:]) / 2
    crossed = {tuple(v) for v in g.world_to_cell(np.array([x, y]) + mid[:, None] * d)}
    end = tuple(g.world_to_cell(np.array([x, y]) + rng * d))
    st_ = g.states()
    assert st_[end] == CELL_OCCUPIED
    assert all(st_[c] == CELL_FREE for c in crossed - {end})
    assert {tuple(c) for c in np.argwhere(st_ != CELL_UNKNOWN)} == crossed | {end}  # no stray cells


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 0.7))
def test_invalid_beams_are_the_same_as_no_beams(seed, bad_fraction):
    """NaN, inf and out-of-range returns carry no information: a scan with them maps exactly like
    the scan whose bad beams are moved beyond max range (no return)."""
    rng = np.random.default_rng(seed)
    n = 90
    ranges = rng.uniform(0.3, 3.0, n).astype(np.float32)
    bad = rng.random(n) < bad_fraction
    dirty = ranges.copy()
    dirty[bad] = rng.choice(np.array([np.nan, np.inf, -1.0, 0.0], np.float32), bad.sum())
    clean = ranges.copy()
    clean[bad] = np.nan
    pose = Pose2D(0.3, -0.2, 0.4)
    a = OccupancyMapper(0.1, initial_half_size_m=4.0).update(LaserScan2D(dirty, -math.pi, 2 * math.pi / n, 0.1, 8.0), pose).grid
    b = OccupancyMapper(0.1, initial_half_size_m=4.0).update(LaserScan2D(clean, -math.pi, 2 * math.pi / n, 0.1, 8.0), pose).grid
    np.testing.assert_array_equal(a.log_odds, b.log_odds)
    assert np.isfinite(a.log_odds).all()


def test_a_map_that_would_not_fit_in_memory_is_refused_by_name():
    m = OccupancyMapper(0.05)
    m.update(_room_scan(Pose2D(0.0, 0.0, 0.0)), Pose2D(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"would grow to .* at 0.05 m/cell .*coarser resolution_m"):
        # 5 km away: a bare MemoryError (37 GiB) before
        m.update(_room_scan(Pose2D(0.0, 0.0, 0.0), stamp=1), Pose2D(5000.0, 5000.0, 0.0))
    assert m.grid.shape == OccupancyMapper(0.05).update(_room_scan(Pose2D(0.0, 0.0, 0.0)), Pose2D(0.0, 0.0, 0.0)).grid.shape
    with pytest.raises(ValueError, match="would grow to"):
        OccupancyMapper(1e-5).update(_room_scan(Pose2D(0.0, 0.0, 0.0)), Pose2D(0.0, 0.0, 0.0))
