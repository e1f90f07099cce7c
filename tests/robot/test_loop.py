"""The robot loop: sensor matching by stamp, landmarks placed with the scan and pose of their time."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hybridfocus.mapping import SemanticMapper
from hybridfocus.robot import PoseTrack, RobotLoop, ScanTrack, compose, interpolate, inverse
from hybridfocus.sim.turtlebot import Lds01Model, TurtleBotSim
from hybridfocus.types import Detections, FocusPoint, LaserScan2D, PerplexityMap, Pose2D

finite = st.floats(-50, 50, allow_nan=False)
angle = st.floats(-3.1, 3.1, allow_nan=False)


@given(finite, finite, angle, finite, finite, angle)
def test_compose_inverse_is_identity(x, y, t, u, v, s):
    a, b = Pose2D(x, y, t), Pose2D(u, v, s)
    e = compose(a, inverse(a))
    assert abs(e.x_m) < 1e-9 and abs(e.y_m) < 1e-9 and abs(math.sin(e.yaw_rad)) < 1e-9
    # (a ⊕ b) maps b's origin where a maps b's position
    ab = compose(a, b)
    np.testing.assert_allclose([ab.x_m, ab.y_m], a.transform_xy(np.array([u, v])), atol=1e-9)
    back = compose(inverse(a), ab)
    assert back.x_m == pytest.approx(u, abs=1e-7) and back.y_m == pytest.approx(v, abs=1e-7)


def test_interpolate_takes_the_short_way_round():
    p = interpolate(Pose2D(0, 0, math.radians(170)), Pose2D(2, 4, math.radians(-170)), 0.5)
    assert (p.x_m, p.y_m) == (1.0, 2.0)
    assert abs(abs(p.yaw_rad) - math.pi) < 1e-9


def test_pose_track_interpolates_holds_and_bounds():
    tr = PoseTrack(max_poses=4, hold_s=0.1)
    assert tr.at(0) is None
    for k in range(6):
        tr.add(k * 100_000_000, Pose2D(k * 1.0, 0.0, 0.0))
    assert len(tr) == 4  # bounded
    assert tr.at(350_000_000).x_m == pytest.approx(3.5)
    assert tr.at(550_000_000).x_m == 5.0  # held 50 ms past the newest
    assert tr.at(700_000_000) is None  # beyond the hold
    assert tr.at(50_000_000) is None  # dropped from the window, beyond the hold of the oldest
    tr.add(10, Pose2D(9, 9, 0))
    assert tr.n_out_of_order == 1


def test_scan_track_nearest_within_tolerance():
    tr = ScanTrack(tolerance_s=0.1)
    for t in (0, 200_000_000, 400_000_000):
        tr.add(LaserScan2D(np.ones(4, np.float32), 0.0, 0.1, 0.1, 5.0, t))
    assert tr.nearest(260_000_000).stamp_ns == 200_000_000
    assert tr.nearest(340_000_000).stamp_ns == 400_000_000
    assert tr.nearest(300_000_000).stamp_ns == 400_000_000  # a tie goes to the later scan
    assert tr.nearest(600_000_000) is None


@dataclass(frozen=True)
class _Step:
    frame_index: int
    focus: FocusPoint
    perplexity: PerplexityMap | None
    perplexity_frame: int | None
    detections: Detections | None


class _TruthPipeline:
    """Stands in for the hybrid pipeline: at frame i it reports frame i-1's true boxes (the
    one-frame lag of the real pipeline), so only the loop's matching decides the positions."""

    def __init__(self, truth_by_stamp: dict[int, Detections]) -> None:
        self.truth = truth_by_stamp
        self.prev: int | None = None
        self.i = 0

    def step(self, image, stamp_ns):
        prev, self.prev = self.prev, stamp_ns
        i, self.i = self.i, self.i + 1
        if prev is None:
            return _Step(i, FocusPoint(None, 0.0, "none", stamp_ns), None, None, None)
        pm = PerplexityMap(np.zeros((2, 2), np.float32), 32, prev)
        return _Step(i, FocusPoint(None, 0.0, "none", prev, label="x"), pm, i - 1, self.truth[prev])


def _spin_world(rate_rad_s: float = 1.2, duration_s: float = 4.0):
    """A robot turning on the spot among the cylinders: camera 30 Hz, odometry 50 Hz, LiDAR 5 Hz
    with stamps offset by 70 ms from the camera's."""
    sim = TurtleBotSim(lidar=Lds01Model(noise_scale=0.0), render=False, random_state=0)
    start = Pose2D(-0.55, 0.55, 0.0)

    def pose(t_ns: int) -> Pose2D:
        return Pose2D(start.x_m, start.y_m, math.remainder(rate_rad_s * t_ns * 1e-9, 2 * math.pi))

    end = int(duration_s * 1e9)
    events = []
    for t in range(0, end, 20_000_000):
        events.append((t, 0, "pose", pose(t)))
    for t in range(70_000_000, end, 200_000_000):
        events.append((t, 1, "scan", sim.frame(pose(t), t).scan))
    truth = {}
    for t in range(0, end, 33_333_333):
        f = sim.frame(pose(t), t)
        keep = [k for k in range(len(f.truth)) if f.visible_fraction[k] > 0.9 and not f.truncated[k]]
        truth[t] = f.truth[np.array(keep, dtype=np.int64)]
        events.append((t, 2, "image", None))
    events.sort(key=lambda e: (e[0], e[1]))
    return sim, events, truth


def _errors(sim, landmarks):
    true = {o.label: [] for o in sim.world.objects}
    for o in sim.world.objects:
        true[o.label].append((o.x_m, o.y_m))
    errs = []
    for lm in landmarks:
        d = min(math.hypot(lm.mean_xy_m[0] - x, lm.mean_xy_m[1] - y) for x, y in true[lm.label])
        errs.append(d)
    return np.array(errs)


def _replay(loop, events, image=None):
    """Hand a stream of (t, order, kind, value) events to the loop, in the stream's order."""
    for t, _, kind, value in events:
        if kind == "pose":
            loop.add_pose(t, value)
        elif kind == "scan":
            loop.add_scan(value)
        elif image is not None:
            loop.step(image, t)
    loop.flush()
    return loop


def _truth_loop(sim, truth):
    return RobotLoop(_TruthPipeline(truth), camera=sim.camera, mount=sim.mount, goals=False, min_sightings=2)


def test_loop_places_each_focus_with_the_scan_and_pose_of_its_time():
    sim, events, truth = _spin_world()
    loop = _replay(_truth_loop(sim, truth), events, np.zeros((sim.camera.height_px, sim.camera.width_px, 3), np.uint8))
    errs = _errors(sim, loop.landmarks)
    assert len(loop.landmarks) >= 5, loop.counts
    assert errs.max() < 0.03, errs
    # no duplicates: one landmark per object
    assert len(loop.landmarks) == len({(lm.label, round(lm.mean_xy_m[0], 1), round(lm.mean_xy_m[1], 1)) for lm in loop.landmarks})
    assert loop.counts["scans_mapped"] == loop.counts["scans"] == 20
    # every frame waited for the scan after it, so each got the nearest (at most 100 ms away)
    assert loop.counts["frames_without_scan"] == 0 and loop.counts["frames_without_pose"] == 0


def test_late_odometry_and_scans_wait_for_each_other():
    """Live sensors arrive late: odometry 0.3 s and scans 0.25 s after their stamps (a loaded
    robot). The frames wait for them and land where they did with everything on time."""
    sim, events, truth = _spin_world()
    delay = {"pose": 300_000_000, "scan": 250_000_000, "image": 0}
    late = sorted(events, key=lambda e: (e[0] + delay[e[2]], e[1]))
    image = np.zeros((sim.camera.height_px, sim.camera.width_px, 3), np.uint8)
    loops = [_replay(_truth_loop(sim, truth), stream, image) for stream in (events, late)]
    a, b = ([(lm.label, lm.n, *lm.mean_xy_m) for lm in sorted(lp.landmarks, key=lambda m: tuple(m.mean_xy_m))] for lp in loops)
    assert len(a) >= 5 and np.allclose(np.array([x[1:] for x in a]), np.array([x[1:] for x in b]), atol=1e-9)
    assert [x[0] for x in a] == [x[0] for x in b]
    assert loops[1].counts["frames_without_pose"] == 0


def test_latest_scan_and_pose_misplace_a_turning_robots_objects():
    """What the loop replaces: the same stream with the latest scan and pose (the test above
    would fail this way)."""
    sim, events, truth = _spin_world()
    mapper = SemanticMapper(sim.camera, mount=sim.mount, min_sightings=2)
    scan = pose = None
    prev = None
    for t, _, kind, value in events:
        if kind == "pose":
            pose = value
        elif kind == "scan":
            scan = value
        elif prev is not None and scan is not None and pose is not None:
            mapper.observe(scan, pose, truth[prev])
        prev = t if kind == "image" else prev
    errs = _errors(sim, mapper.landmarks_.confirmed(2))
    assert errs.size and errs.max() > 0.3, errs  # landmarks at the wrong place (the loop: all < 3 cm)


def test_loop_without_camera_builds_the_grid_only():
    sim, events, _ = _spin_world(duration_s=1.0)
    loop = _replay(RobotLoop(None, goals=False), events)  # no images: the sensors alone
    assert loop.counts["scans_mapped"] == 5
    assert (loop.grid.states() != 0).sum() > 100
    assert loop.landmarks == []


def test_scans_without_odometry_are_counted_not_mapped():
    loop = RobotLoop(None, goals=False, pose_hold_s=0.1)
    loop.add_pose(1_000_000_000, Pose2D(0, 0, 0))
    loop.add_scan(LaserScan2D(np.ones(8, np.float32), 0.0, 0.1, 0.1, 5.0, 0))  # 1 s before any pose
    loop.flush()
    assert loop.counts["scans_without_pose"] == 1 and loop.counts["scans_mapped"] == 0


def test_bad_inputs_are_named():
    with pytest.raises(TypeError, match="pipeline"):
        RobotLoop(object())
    with pytest.raises(ValueError, match="hfov_deg"):
        RobotLoop(None, hfov_deg=200)
    loop = RobotLoop(None)
    with pytest.raises(TypeError, match="pose must be Pose2D"):
        loop.add_pose(0, (1, 2, 3))
    with pytest.raises(TypeError, match="scan must be LaserScan2D"):
        loop.add_scan(np.ones(3))


def test_goals_check_clearance_on_an_external_map():
    """Goals on a SLAM map (an external /map) before the robot's own scans have built a grid."""
    from hybridfocus.mapping import OccupancyGrid
    from hybridfocus.ros.convert import grid_to_msg, occupancy_grid_from_msg
    from types import SimpleNamespace

    lo = np.full((60, 60), -5.0, np.float32)  # 3 m x 3 m, free, origin (-1.5, -1.5)
    slam = OccupancyGrid(lo, 0.05, (-1.5, -1.5))
    vec = lambda: SimpleNamespace(x=0.0, y=0.0, z=0.0)  # noqa: E731
    msg = grid_to_msg(slam, 1, "map", lambda: SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(secs=0, nsecs=0), frame_id=""),
        info=SimpleNamespace(resolution=0.0, width=0, height=0,
                             origin=SimpleNamespace(position=vec(), orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0))),
        data=[]))
    back = occupancy_grid_from_msg(msg)
    np.testing.assert_array_equal(back.states(), slam.states())
    assert back.origin_xy_m == (-1.5, -1.5) and back.resolution_m == 0.05
    loop = RobotLoop(None)
    loop.add_pose(0, Pose2D(0.0, 0.0, 0.0))
    target = [SimpleNamespace(index=-1, sighting=SimpleNamespace(xy_m=np.array([1.0, 0.0])))]
    loop.set_external_map(back)  # no scan yet: the loop's own grid is empty
    d = loop._seek(target, None)
    assert d.status == "new" and abs(d.goal.x_m - 0.5) < 1e-6  # the standoff point is free on the SLAM map
    with pytest.raises(TypeError, match="OccupancyGrid"):
        loop.set_external_map(np.zeros((2, 2)))


class _CentreFocus:
    """A focus at the image centre of every frame, describing that frame."""

    def __init__(self) -> None:
        self.i = 0

    def step(self, image, stamp_ns):
        i, self.i = self.i, self.i + 1
        pm = PerplexityMap(np.ones((4, 5), np.float32), 32, stamp_ns)
        return _Step(i, FocusPoint(np.array([80.0, 60.0]), 3.0, "bottom_up", stamp_ns), pm, i, None)


def test_a_loop_in_open_space_steps_without_a_map_and_maps_once_a_return_comes():
    from hybridfocus.cli._robot import robot_summary

    loop = RobotLoop(_CentreFocus(), hfov_deg=60, min_sightings=1)
    img = np.zeros((120, 160, 3), np.uint8)

    def scan(r, t):
        return LaserScan2D(np.full(360, r), -math.pi, 2 * math.pi / 360, 0.1, 10.0, t)

    for i in range(4):  # every range out to infinity: no return ("the occupancy map is empty" on every frame before)
        t = i * 100_000_000
        r = loop.step(img, t, scan=scan(math.inf, t), pose=Pose2D(0.1 * i, 0.0, 0.0))
        assert r.goal is None or r.goal.status in ("none", "blocked")
    loop.flush()
    assert not loop.has_map and loop.counts["scans"] == 4
    s = robot_summary(loop, {})
    assert s["grid_cells"] is None and s["resolution_m"] == loop.mapper.resolution_m
    with pytest.raises(ValueError, match="4 scan\\(s\\) integrated, none with a usable return"):
        loop.grid
    t = 500_000_000
    r = loop.step(img, t, scan=scan(3.0, t), pose=Pose2D(0.5, 0.0, 0.0))  # a wall 3 m away all round
    loop.flush()
    assert loop.has_map and robot_summary(loop, {})["grid_cells"] is not None
