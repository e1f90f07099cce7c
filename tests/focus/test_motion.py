"""Ego-motion: image motions, camera models against an explicit projection, trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridfocus.egomotion import (
    DownwardCamera,
    EgoMotionSource,
    ForwardCamera,
    ImageMotion,
    NoMotion,
    OdometryMotion,
    PhaseCorrelationMotion,
    PoseTrajectory,
    ShiftTrajectory,
    as_image_motion,
    relative_pose,
)
from hybridfocus.types import Pose2D

W, H = 640, 480


# --------------------------------------------------------------------------- ImageMotion


def test_translation_moves_points_and_boxes():
    m = ImageMotion.translation(5.0, -2.0)
    np.testing.assert_allclose(m.apply([[1.0, 1.0], [10.0, 20.0]]), [[6.0, -1.0], [15.0, 18.0]])
    np.testing.assert_allclose(m.apply_box([0, 0, 10, 10]), [5, -2, 15, 8])
    np.testing.assert_allclose(m.shift_px, [5, -2])
    assert not m.is_identity and ImageMotion.identity().is_identity
    assert ImageMotion.identity().source == "none" and ImageMotion.identity().confidence == 0.0


def test_rotation_box_is_the_bounding_box_of_the_moved_corners():
    c, s = math.cos(math.pi / 2), math.sin(math.pi / 2)
    m = ImageMotion(np.array([[c, -s, 0.0], [s, c, 0.0]]), "odometry", 1.0)
    np.testing.assert_allclose(m.apply_box(np.array([[0, 0, 4, 2]])), [[-2, 0, 0, 4]], atol=1e-12)


def test_composition_and_inverse():
    a = ImageMotion.translation(3.0, 1.0)
    b = ImageMotion(np.array([[0.0, -1.0, 2.0], [1.0, 0.0, 0.0]]), "shift", 1.0)
    p = np.array([7.0, -4.0])
    np.testing.assert_allclose(a.then(b).apply(p), b.apply(a.apply(p)))
    np.testing.assert_allclose(b.inverse().apply(b.apply(p)), p)
    np.testing.assert_allclose(b.shift_at(p), b.apply(p) - p)


def test_as_image_motion_accepts_the_documented_forms():
    assert as_image_motion(None).is_identity
    np.testing.assert_allclose(as_image_motion((1.5, 2.0)).shift_px, [1.5, 2.0])
    np.testing.assert_allclose(as_image_motion(np.eye(2, 3)).matrix, np.eye(2, 3))
    m = ImageMotion.translation(1, 1)
    assert as_image_motion(m) is m
    with pytest.raises(ValueError, match="shape"):
        as_image_motion(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        as_image_motion((math.nan, 0.0))
    with pytest.raises(ValueError, match="source must be one of"):
        ImageMotion(np.eye(2, 3), "gps")
    with pytest.raises(ValueError, match=r"confidence must be in \[0, 1\]"):
        ImageMotion(np.eye(2, 3), "shift", 2.0)


# --------------------------------------------------------------------------- camera models


def project_down(cam: DownwardCamera, pose: Pose2D, ground_xy: np.ndarray) -> np.ndarray:
    """Explicit reference projection of world ground points into a downward camera."""
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    d = ground_xy - [pose.x_m, pose.y_m]
    px = c * d[:, 0] + s * d[:, 1]  # robot frame: forward
    py = -s * d[:, 0] + c * d[:, 1]  # robot frame: left
    mx, my = cam.mount_xy_m
    f, h = cam.focal_px, cam.altitude_m
    return np.stack([W / 2 - (py - my) * f / h, H / 2 - (px - mx) * f / h], axis=1)


def test_relative_pose():
    a = Pose2D(1.0, 2.0, math.pi / 2)
    b = Pose2D(1.0, 3.0, math.pi)
    d = relative_pose(a, b)
    assert d.x_m == pytest.approx(1.0) and d.y_m == pytest.approx(0.0, abs=1e-12)
    assert d.yaw_rad == pytest.approx(math.pi / 2)
    assert relative_pose(Pose2D(0, 0, 3.0), Pose2D(0, 0, -3.0)).yaw_rad == pytest.approx(2 * math.pi - 6.0)


def test_downward_camera_metres_to_pixels():
    cam = DownwardCamera(focal_px=500.0, altitude_m=2.0, image_wh=(W, H))
    fwd = cam.image_motion(Pose2D(0.1, 0.0, 0.0))
    np.testing.assert_allclose(fwd.shift_px, [0.0, 25.0])  # forward: the scene moves down by d f / h
    left = cam.image_motion(Pose2D(0.0, 0.04, 0.0))
    np.testing.assert_allclose(left.shift_px, [10.0, 0.0])  # left: the scene moves right
    assert cam.metres_per_px == pytest.approx(0.004)
    fov = DownwardCamera.from_fov(math.radians(90), 2.0, (W, H))
    assert fov.focal_px == pytest.approx(320.0)


@pytest.mark.parametrize("mount", [(0.0, 0.0), (0.3, -0.1)])
def test_downward_camera_agrees_with_the_explicit_projection(mount):
    rng = np.random.default_rng(1)
    cam = DownwardCamera(focal_px=420.0, altitude_m=1.5, image_wh=(W, H), mount_xy_m=mount)
    for _ in range(20):
        a = Pose2D(*rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi))
        b = Pose2D(a.x_m + rng.normal(0, 0.1), a.y_m + rng.normal(0, 0.1), a.yaw_rad + rng.normal(0, 0.1))
        ground = np.array([a.x_m, a.y_m]) + rng.normal(0, 0.8, (6, 2))
        m = cam.image_motion(relative_pose(a, b))
        np.testing.assert_allclose(m.apply(project_down(cam, a, ground)), project_down(cam, b, ground), atol=1e-6)


def test_forward_camera_yaw_gives_a_horizontal_shift():
    cam = ForwardCamera.from_fov(math.radians(62.2), (W, H))
    f = (W / 2) / math.tan(math.radians(31.1))
    m = cam.image_motion(Pose2D(0.5, 0.0, math.radians(2.0)))  # turning left: the scene moves right
    np.testing.assert_allclose(m.shift_px, [f * math.tan(math.radians(2.0)), 0.0])
    deep = ForwardCamera(f, (W, H), depth_m=4.0).image_motion(Pose2D(0.0, 0.2, 0.0))
    np.testing.assert_allclose(deep.shift_px, [f * 0.2 / 4.0, 0.0])
    with pytest.raises(ValueError, match="too large"):
        cam.image_motion(Pose2D(0, 0, 2.0))


def test_camera_parameters_are_checked():
    with pytest.raises(ValueError, match="altitude_m must be > 0"):
        DownwardCamera(500.0, 0.0, (W, H))
    with pytest.raises(ValueError, match="hfov_rad must be < pi"):
        ForwardCamera.from_fov(4.0, (W, H))
    with pytest.raises(ValueError, match="image_wh"):
        DownwardCamera(500.0, 1.0, (W,))
    with pytest.raises(ValueError, match="mount_xy_m"):
        DownwardCamera(500.0, 1.0, (W, H), mount_xy_m=(0.0, math.inf))


# --------------------------------------------------------------------------- trajectories


def test_pose_trajectory_interpolates_and_unwraps_yaw():
    traj = PoseTrajectory([0.0, 1.0, 2.0], [0.0, 1.0, 1.0], [0.0, 0.0, 2.0], [3.0, -3.0, -3.0])
    p = traj.pose_at(0.5)
    assert p.x_m == pytest.approx(0.5) and p.y_m == 0.0
    # from 3.0 to -3.0 rad is +0.283 rad through pi, not -6 rad
    assert p.yaw_rad == pytest.approx(3.0 + (2 * math.pi - 6.0) / 2)
    d = traj.delta(1.0, 2.0)
    assert math.hypot(d.x_m, d.y_m) == pytest.approx(2.0)
    with pytest.raises(ValueError, match=r"covers t = 0.000 .. 2.000 s"):
        traj.pose_at(2.5)


def test_shift_trajectory_sums_rows_between_times():
    traj = ShiftTrajectory([0.0, 0.1, 0.2, 0.3], [99.0, 1.0, 2.0, 3.0], [99.0, 0.0, -1.0, 0.0])
    np.testing.assert_allclose(traj.between(0.0, 0.3).shift_px, [6.0, -1.0])  # row 0's shift ignored
    np.testing.assert_allclose(traj.between(0.1, 0.25).shift_px, [3.5, -1.0])
    np.testing.assert_allclose(traj.between(0.3, 0.1).shift_px, [-5.0, 1.0])
    assert traj.update(0).is_identity and traj.update(0).source == "shift"
    traj.reset()
    traj.update(100_000_000)
    np.testing.assert_allclose(traj.update(300_000_000).shift_px, [5.0, -1.0])
    with pytest.raises(ValueError, match="covers"):
        traj.update(400_000_000)


def test_trajectory_inputs_are_checked():
    with pytest.raises(ValueError, match="increase strictly: sample 2"):
        ShiftTrajectory([0.0, 1.0, 1.0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="at least two samples"):
        PoseTrajectory([0.0], [0.0], [0.0], [0.0])
    with pytest.raises(ValueError, match="yaw_rad must be finite"):
        PoseTrajectory([0.0, 1.0], [0, 0], [0, 0], [0, math.nan])
    with pytest.raises(ValueError, match=r"dx_px must have shape \(3\)|dx_px must have shape"):
        ShiftTrajectory([0.0, 1.0, 2.0], [0, 0], [0, 0, 0])


def test_odometry_motion_is_a_stateful_ego_motion_source():
    cam = DownwardCamera(500.0, 2.0, (W, H))
    traj = PoseTrajectory([0.0, 1.0], [0.0, 0.4], [0.0, 0.0], [0.0, 0.0])
    odo = OdometryMotion(traj, cam)
    assert isinstance(odo, EgoMotionSource)
    assert odo.update(0).is_identity
    np.testing.assert_allclose(odo.update(500_000_000).shift_px, [0.0, 50.0])
    np.testing.assert_allclose(odo.update(1_000_000_000).shift_px, [0.0, 50.0])
    odo.reset()
    assert odo.update(250_000_000).is_identity
    with pytest.raises(TypeError, match="PoseTrajectory"):
        OdometryMotion("poses.csv", cam)
    with pytest.raises(TypeError, match="image_motion"):
        OdometryMotion(traj, object())
    for source in (NoMotion(), PhaseCorrelationMotion(), ShiftTrajectory([0, 1], [0, 0], [0, 0])):
        assert isinstance(source, EgoMotionSource)
