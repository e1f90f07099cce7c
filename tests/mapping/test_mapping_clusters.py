"""Ranging a wide window by its nearest coherent cluster of returns (issue 13, the room's seed 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridfocus.geometry import PinholeCamera
from hybridfocus.mapping import locate_focus, locate_object, range_clusters
from hybridfocus.types import FocusPoint, LaserScan2D, Pose2D


def _scan(ranges, inc_deg=1.0):
    return LaserScan2D(np.asarray(ranges, np.float32), 0.0, math.radians(inc_deg), 0.12, 3.5)


def _planted(rng=None):
    """360 beams at 1 deg: an object at 1.0 m over beams -5..5 deg, a wall at 2.5 m behind it over
    -20..20 deg, nothing (out of range) elsewhere."""
    r = np.full(360, np.inf)
    deg = (np.arange(360) + 180) % 360 - 180
    r[np.abs(deg) <= 20] = 2.5
    r[np.abs(deg) <= 5] = 1.0
    if rng is not None:
        r = np.where(np.isfinite(r), r * (1 + 0.035 * rng.standard_normal(360)), r)
    return _scan(r)


def test_range_clusters_splits_at_depth_steps_and_keeps_noisy_surfaces_whole():
    rng = np.random.default_rng(0)
    near = 1.0 * (1 + 0.035 * rng.standard_normal(12))
    far = 2.5 * (1 + 0.035 * rng.standard_normal(20))
    cl = range_clusters(np.concatenate([far[:10], near, far[10:]]))
    assert [c.size for c in cl] == [10, 12, 10]
    assert cl[1].tolist() == list(range(10, 22))


def test_range_clusters_skips_short_dropouts_and_splits_at_long_ones():
    r = np.array([2.0, 2.0, np.nan, 0.0, 2.0, np.inf, np.inf, np.inf, 2.0])
    assert [c.tolist() for c in range_clusters(r, max_gap=2)] == [[0, 1, 4], [8]]
    assert range_clusters(np.full(4, np.nan)) == []


def test_window_over_object_and_background_ranged_on_the_object():
    scan = _planted()
    hw = math.radians(18)  # the window spans the object and the wall behind it
    old = locate_object(0.0, scan, Pose2D(0, 0, 0), half_width_cam_rad=hw, depth="surface")
    new = locate_object(0.0, scan, Pose2D(0, 0, 0), half_width_cam_rad=hw, depth="surface", ranging="nearest_cluster")
    assert old.range_m == pytest.approx(2.5)  # the median: on the wall
    assert new.range_m == pytest.approx(1.0)
    assert new.xy_m == pytest.approx([1.0, 0.0], abs=1e-6)
    assert new.n_beams == 11


def test_window_over_two_objects_not_placed_between_them():
    # beams 0..14 deg at 1.0 m, 15..29 deg at 2.0 m: the median (1.5 m) lies in free space
    r = np.full(360, np.inf)
    r[0:15], r[15:30] = 1.0, 2.0
    scan = _scan(r)
    b, hw = math.radians(14.5), math.radians(15)
    old = locate_object(b, scan, Pose2D(0, 0, 0), half_width_cam_rad=hw, depth="surface")
    new = locate_object(b, scan, Pose2D(0, 0, 0), half_width_cam_rad=hw, depth="surface", ranging="nearest_cluster")
    assert old.range_m == pytest.approx(1.5)
    assert new.range_m == pytest.approx(1.0)
    assert new.bearing_rad == pytest.approx(math.radians(7.0))  # the near object's centre


def test_noisy_planted_scan_and_centre_depth():
    rng = np.random.default_rng(3)
    for _ in range(20):
        fix = locate_object(0.0, _planted(rng), Pose2D(0, 0, 0), half_width_cam_rad=math.radians(18),
                            depth="centre", ranging="nearest_cluster")
        assert 1.0 < fix.range_m < 1.2  # the centre of a 5 deg half-width object behind a 1.0 m front
        assert abs(fix.bearing_rad) < math.radians(1.5)


def test_a_window_on_one_surface_ranges_as_the_median():
    r = np.full(360, 2.0)
    fix_m = locate_object(0.0, _scan(r), Pose2D(0, 0, 0), half_width_cam_rad=math.radians(10), depth="surface")
    fix_c = locate_object(0.0, _scan(r), Pose2D(0, 0, 0), half_width_cam_rad=math.radians(10), depth="surface",
                          ranging="nearest_cluster")
    assert fix_c.range_m == pytest.approx(fix_m.range_m)
    assert fix_c.xy_m == pytest.approx(fix_m.xy_m)


def test_locate_focus_ranges_a_wide_curious_region_on_the_object():
    cam = PinholeCamera.from_focal_or_hfov((640, 480), None, 62.2)
    # a region over the middle 70 % of the image: about +-19 deg (+-15 deg of it vote), the object within +-5 deg
    focus = FocusPoint(np.array([320.0, 240.0]), 1.0, "bottom_up", 0, box_xyxy_px=np.array([100.0, 150.0, 540.0, 330.0]))
    lb = locate_focus(focus, _planted(), Pose2D(0, 0, 0), cam)
    assert lb.sighting is not None
    assert lb.sighting.xy_m == pytest.approx([1.0, 0.0], abs=1e-6)
    old = locate_focus(focus, _planted(), Pose2D(0, 0, 0), cam, ranging="median")
    assert old.range_m == pytest.approx(2.5)


def test_ranging_must_be_known():
    with pytest.raises(ValueError, match="ranging"):
        locate_object(0.0, _planted(), Pose2D(0, 0, 0), ranging="closest")
