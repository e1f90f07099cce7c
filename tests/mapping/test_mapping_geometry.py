"""Pixel -> bearing -> range -> map position (thesis chapter 2 geometry)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus.mapping import (
    CameraIntrinsics,
    SensorMount,
    bearing_from_hfov,
    bearing_from_pinhole,
    beams_in_window,
    locate_object,
    object_position,
    object_position_pinhole,
    robust_range,
    thesis_heading_deg,
    wrap_angle_rad,
)
from hybridfocus.sim import SimObject, TurtleBotWorld, simulate_scan, Lds01Model
from hybridfocus.types import LaserScan2D, Pose2D

FOV = 62.2
W = 640


def _scan(ranges, inc_deg=1.0, rmin=0.12, rmax=3.5):
    return LaserScan2D(np.asarray(ranges, np.float32), 0.0, math.radians(inc_deg), rmin, rmax)


def _world(*objs, walls=None):
    return TurtleBotWorld(tuple(objs), np.zeros((0, 4)) if walls is None else np.asarray(walls, float))


def test_thesis_equations_2_1_and_2_2():
    # left edge: a_FOV/2; centre: 0; right edge: 360 - a_FOV/2 (equation 2.2)
    assert thesis_heading_deg(0, W, FOV) == pytest.approx(FOV / 2)
    assert thesis_heading_deg(W / 2, W, FOV) == pytest.approx(0.0)
    assert thesis_heading_deg(W, W, FOV) == pytest.approx(360 - FOV / 2)
    x = 500.0  # right of centre: h = 360 - (x a/p - a/2)
    assert thesis_heading_deg(x, W, FOV) == pytest.approx(360 - (x * FOV / W - FOV / 2))
    x = 100.0  # left of centre: h = a/2 - x a/p
    assert thesis_heading_deg(x, W, FOV) == pytest.approx(FOV / 2 - x * FOV / W)


@given(st.floats(0, W))
def test_signed_bearing_matches_thesis_heading(x):
    b = bearing_from_hfov(x, W, FOV)
    assert -math.pi <= b < math.pi
    h = math.radians(thesis_heading_deg(x, W, FOV))
    assert wrap_angle_rad(b - h) == pytest.approx(0.0, abs=1e-9)


def test_wrap_angle():
    assert wrap_angle_rad(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle_rad(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(wrap_angle_rad(np.array([0.0, 2 * math.pi, 7.0])), [0.0, 0.0, 7.0 - 2 * math.pi])


@given(st.floats(-0.5, 0.5), st.floats(0.3, 5.0))
def test_pinhole_bearing_inverts_projection(angle, depth):
    cam = CameraIntrinsics.from_hfov(FOV, W, 480)
    # a point at bearing `angle` (CCW = left) projects to column cx - fx tan(angle)
    x = cam.cx_px - cam.fx_px * math.tan(angle)
    if not 0 <= x <= W:
        return
    assert bearing_from_pinhole(x, cam) == pytest.approx(angle, abs=1e-9)


def test_linear_hfov_mapping_differs_from_pinhole_off_centre():
    cam = CameraIntrinsics.from_hfov(FOV, W, 480)
    assert cam.hfov_deg == pytest.approx(FOV)
    for x in (0.0, W / 2, W):
        assert bearing_from_hfov(x, W, FOV) == pytest.approx(bearing_from_pinhole(x, cam), abs=1e-9)
    err = abs(math.degrees(bearing_from_hfov(W * 0.75, W, FOV) - bearing_from_pinhole(W * 0.75, cam)))
    assert 1.0 < err < 1.5  # the linear mapping is off by ~1.2 degrees a quarter-width from the centre


@pytest.mark.parametrize("x", [-1.0, W + 0.5, float("nan")])
def test_pixel_outside_image_raises(x):
    with pytest.raises(ValueError, match="x_cen_px"):
        bearing_from_hfov(x, W, FOV)
    with pytest.raises(ValueError, match="x_cen_px"):
        bearing_from_pinhole(x, CameraIntrinsics.from_hfov(FOV, W, 480))


def test_robust_range_ignores_invalid_returns():
    r = np.full(360, 3.0, np.float32)
    r[[358, 359, 0, 1, 2]] = [np.nan, np.inf, 0.0, 5.0, 1.0]  # NaN, inf, zero, over range, valid
    r[[3, 357]] = [1.2, 1.1]
    s = _scan(r)
    assert robust_range(s, 0.0, math.radians(3.1)) == pytest.approx(1.1)  # median of 1.0, 1.2, 1.1
    assert robust_range(s, 0.0, 0.0) is None  # the nearest beam (0) reads 0: no echo
    assert robust_range(s, math.radians(2), 0.0) == pytest.approx(1.0)


def test_robust_range_window_wraps_across_the_scan_seam():
    s = _scan(np.arange(360, dtype=np.float32) * 0.001 + 1.0)
    idx = beams_in_window(s, math.radians(-0.2), math.radians(1.5))
    assert sorted(idx.tolist()) == [0, 1, 359]
    idx = beams_in_window(s, 2 * math.pi - math.radians(0.2), math.radians(1.5))
    assert sorted(idx.tolist()) == [0, 1, 359]


def test_all_invalid_scan_gives_no_position():
    s = _scan(np.zeros(360))
    assert robust_range(s, 0.3, 0.2) is None
    assert object_position(320, W, FOV, s, Pose2D(0, 0, 0), box_width_px=40) is None
    s = _scan(np.full(360, np.nan))
    assert locate_object(0.0, s, Pose2D(0, 0, 0), half_width_cam_rad=0.1) is None


def test_object_position_thesis_geometry():
    s = _scan(np.full(360, 2.0, np.float32))
    pose = Pose2D(1.0, -2.0, math.pi / 2)
    x, y = object_position(320, W, FOV, s, pose)
    assert (x, y) == pytest.approx((1.0, 0.0))
    # a box at the left image edge is hfov/2 to the left of the heading
    x, y = object_position(0, W, FOV, s, pose)
    a = math.pi / 2 + math.radians(FOV / 2)
    assert (x, y) == pytest.approx((1.0 + 2 * math.cos(a), -2.0 + 2 * math.sin(a)), abs=1e-6)


def test_object_position_surface_vs_centre_depth():
    cyl = SimObject("c", "cylinder", 2.0, 0.0, 0.2, 0.5)
    world = _world(cyl)
    scan = simulate_scan(world, Pose2D(0, 0, 0), mount=SensorMount(), model=Lds01Model(noise_scale=0))
    cam = CameraIntrinsics.from_hfov(FOV, W, 480)
    hw = math.asin(0.2 / 2.0)
    x0 = cam.cx_px - cam.fx_px * math.tan(hw)
    x1 = cam.cx_px + cam.fx_px * math.tan(hw)
    surf = object_position_pinhole(W / 2, cam, scan, Pose2D(0, 0, 0), box_x0_px=x0, box_x1_px=x1, depth="surface")
    cent = object_position_pinhole(W / 2, cam, scan, Pose2D(0, 0, 0), box_x0_px=x0, box_x1_px=x1, depth="centre")
    # the thesis maps the front surface (median of the beams on the arc): off by about the radius
    assert 1.8 <= surf[0] <= 1.85 and abs(surf[1]) < 1e-6
    assert math.hypot(cent[0] - 2.0, cent[1]) < 0.005


@settings(max_examples=25, deadline=None)
@given(st.floats(1.0, 3.0), st.floats(-0.4, 0.4), st.floats(-math.pi, math.pi), st.floats(0.05, 0.3))
def test_mounting_offset_parallax_is_resolved(dist, bearing, yaw, radius):
    """Camera 0.076 m ahead of the base, LiDAR 0.064 m behind and rotated: exact box -> exact centre."""
    mount = SensorMount(camera=Pose2D(0.076, 0.02, 0.0), lidar=Pose2D(-0.064, 0.0, 0.3))
    pose = Pose2D(0.5, -0.3, yaw)
    cam_xy = pose.transform_xy(np.array([0.076, 0.02]))
    a = yaw + bearing
    centre = cam_xy + dist * np.array([math.cos(a), math.sin(a)])
    world = _world(SimObject("c", "cylinder", float(centre[0]), float(centre[1]), radius, 0.5))
    model = Lds01Model(n_beams=1440, noise_scale=0, range_max_m=10)
    scan = simulate_scan(world, pose, mount=mount, model=model)
    hw = math.asin(radius / dist)
    fix = locate_object(bearing, scan, pose, half_width_cam_rad=hw, mount=mount, depth="centre", window_fraction=0.8)
    assert fix is not None
    assert np.hypot(*(fix.xy_m - centre)) < 0.004
    # without the offsets the same data land in the wrong place
    wrong = locate_object(bearing, scan, pose, half_width_cam_rad=hw, depth="centre", window_fraction=0.8)
    assert wrong is None or np.hypot(*(wrong.xy_m - centre)) > np.hypot(*(fix.xy_m - centre))


def test_occluded_box_gets_no_position():
    # target at 2.5 m, an occluder at 1.2 m just left of the box's left edge
    target = SimObject("t", "cylinder", 2.5, 0.0, 0.2, 0.5)
    occl = SimObject("o", "cylinder", 1.2, 0.14, 0.08, 0.5)
    scan = simulate_scan(_world(target, occl), Pose2D(0, 0, 0), mount=SensorMount(), model=Lds01Model(noise_scale=0))
    hw = math.asin(0.2 / 2.5)
    assert locate_object(0.0, scan, Pose2D(0, 0, 0), half_width_cam_rad=hw * 0.6, reject_occluded=False) is not None
    assert locate_object(0.0, scan, Pose2D(0, 0, 0), half_width_cam_rad=hw * 0.6, reject_occluded=True) is None
    alone = simulate_scan(_world(target), Pose2D(0, 0, 0), mount=SensorMount(), model=Lds01Model(noise_scale=0))
    assert locate_object(0.0, alone, Pose2D(0, 0, 0), half_width_cam_rad=hw, reject_occluded=True) is not None


def test_bad_arguments_raise():
    s = _scan(np.full(360, 2.0))
    with pytest.raises(ValueError, match="depth"):
        locate_object(0.0, s, Pose2D(0, 0, 0), depth="middle")
    with pytest.raises(ValueError, match="bearing_cam_rad"):
        locate_object(float("nan"), s, Pose2D(0, 0, 0))
    with pytest.raises(ValueError, match="half_width_cam_rad"):
        locate_object(0.0, s, Pose2D(0, 0, 0), half_width_cam_rad=-0.1)
    with pytest.raises(ValueError, match="box_x1_px"):
        object_position_pinhole(320, CameraIntrinsics.from_hfov(FOV, W, 480), s, Pose2D(0, 0, 0), box_x0_px=300, box_x1_px=200)
    with pytest.raises(ValueError, match="hfov_deg"):
        CameraIntrinsics.from_hfov(180, W, 480)
