"""`hybridfocus run LOG --scan --odom`: the robot loop over recordings (a real laser log, a
simulated TurtleBot bag) and `hybridfocus sim turtlebot --bag`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hybridfocus.cli import main
from hybridfocus.io.maps import read_map_pgm_yaml
from hybridfocus.io.robot_log import RobotLogSource
from hybridfocus.mapping import CELL_FREE, CELL_OCCUPIED
from hybridfocus.robot import PoseTrack

UWB = Path(__file__).resolve().parents[1] / "fixtures" / "uwb_ro_2007.bag"


def run_cli(*argv):
    return main([str(a) for a in argv])


def _sensors(path):
    src = RobotLogSource(path, scan_topic="/scan", odom_topic="/odom")
    mount, info = src.mount_from_tf()
    scans, poses = [], PoseTrack(max_poses=100_000)

    class L:
        def add_scan(self, s):
            scans.append(s)

        def add_pose(self, t, p):
            poses.add(t, p)

    src.listener = L()
    src.replay_sensors()
    return mount, info, scans, poses


def _points(scan, pose, lidar, fraction):
    sx, sy = pose.transform_xy(np.array([lidar.x_m, lidar.y_m]))
    ok = scan.valid_mask()
    r = scan.ranges_m[ok].astype(np.float64) * fraction
    a = scan.angles_rad[ok] + pose.yaw_rad + lidar.yaw_rad
    return np.stack([sx + r * np.cos(a), sy + r * np.sin(a)], axis=1)


@pytest.fixture(scope="module")
def uwb_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("uwb") / "out"
    assert run_cli("run", UWB, "--scan", "/scan", "--odom", "/odom", "--out", out) == 0
    return out


def test_laser_only_log_builds_the_grid(uwb_run):
    s = json.loads((uwb_run / "summary.json").read_text())
    assert s["status"] == "complete" and s["frames"] == 0 and "no camera" in s["note"]
    r = s["robot"]
    assert r["scans"] == r["scans_mapped"] == 343 and r["scans_without_pose"] == 0
    assert r["sensors"]["lidar_pose"] == [0.095, 0.0, 0.0]  # from /tf_static base_link -> laser
    for name in ("map.pgm", "map.yaml", "map.png", "landmarks.json"):
        assert (uwb_run / name).stat().st_size > 0
    assert json.loads((uwb_run / "landmarks.json").read_text()) == []


def test_laser_only_grid_agrees_with_the_beams(uwb_run):
    grid = read_map_pgm_yaml(uwb_run / "map.yaml")
    st = grid.states()
    mount, _, scans, poses = _sensors(UWB)
    free = []
    for s in scans:
        free.append(np.mean(grid.state_at(_points(s, poses.at(s.stamp_ns), mount.lidar, 0.5)) == CELL_FREE))
    assert np.mean(free) > 0.97  # mid-rays on free cells
    # the last scans' endpoints on occupied cells (within one cell; odometry drift lets later
    # scans clear what earlier ones saw, so the newest are the ones to check)
    hits = []
    for s in scans[-20:]:
        rc = grid.world_to_cell(_points(s, poses.at(s.stamp_ns), mount.lidar, 1.0))
        near = np.zeros(len(rc), bool)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                near |= st[np.clip(rc[:, 0] + dr, 0, st.shape[0] - 1), np.clip(rc[:, 1] + dc, 0, st.shape[1] - 1)] == CELL_OCCUPIED
        hits.append(near.mean())
    assert np.mean(hits) > 0.8


def test_same_log_in_a_ros2_bag_gives_the_same_map(uwb_run, tmp_path):
    from rosbags.convert import convert

    ros2 = tmp_path / "uwb_ros2"
    convert([UWB], ros2, "mcap", 8, None, "file", None, None, [], [], [], [])
    out = tmp_path / "out2"
    assert run_cli("run", ros2, "--scan", "/scan", "--odom", "/odom", "--out", out, "--no-report") == 0
    assert (out / "map.pgm").read_bytes() == (uwb_run / "map.pgm").read_bytes()


@pytest.mark.parametrize("argv, message", [
    (("--scan", "/scan"), "--scan and --odom go together"),
    (("--scan", "/nope", "--odom", "/odom"), "no topic '/nope'"),
    (("--scan", "/odom", "--odom", "/odom"), "is nav_msgs/msg/Odometry, not sensor_msgs/msg/LaserScan"),
    (("--scan", "/scan", "--odom", "/odom", "--fps", "5"), "--fps cannot be used"),
])
def test_bad_robot_options_are_named(tmp_path, caplog, argv, message):
    assert run_cli("run", UWB, "--out", tmp_path / "o", *argv) == 2
    assert message in caplog.text


def test_scan_and_odom_on_a_video_say_they_need_a_robot_log(tmp_path, caplog):
    import cv2

    video = tmp_path / "v.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (64, 48))
    for _ in range(3):
        w.write(np.zeros((48, 64, 3), np.uint8))
    w.release()
    assert run_cli("run", video, "--scan", "/scan", "--odom", "/odom", "--out", tmp_path / "o") == 2
    assert "--scan/--odom read a robot log" in caplog.text and "Unrecognized storage format" not in caplog.text


def test_sim_bag_holds_camera_laser_odometry_and_tf(turtlebot_bag):
    src = RobotLogSource(turtlebot_bag / "tb.bag", scan_topic="/scan", odom_topic="/odom")
    assert src.topic == "/camera/rgb/image_raw/compressed" and src.frame_count == 200
    mount, info = src.mount_from_tf()
    assert info["camera_frame"] == "camera_rgb_optical_frame" and info["base_frame"] == "base_footprint"
    # the optical frame's z axis points along the base's x axis: the camera looks forward
    assert mount.camera.x_m == pytest.approx(0.076) and mount.camera.yaw_rad == pytest.approx(0.0, abs=1e-9)
    assert mount.lidar.x_m == pytest.approx(-0.064)
    assert not (turtlebot_bag / "tb.bag.part").exists()


def test_replaying_the_sim_bag_gives_the_simulators_landmarks(turtlebot_bag, tmp_path):
    out = tmp_path / "replay"
    assert run_cli("run", turtlebot_bag / "tb.bag", "--scan", "/scan", "--odom", "/odom", "--hfov-deg", "62.2",
                   "--focus", "hybrid", "--detect-every", "1", "--map-classes", "cat,cup,motorcycle,person",
                   "--no-video", "--mcap", tmp_path / "replay.mcap", "--out", out) == 0
    sim = json.loads((turtlebot_bag / "sim" / "landmarks.json").read_text())
    got = json.loads((out / "landmarks.json").read_text())
    assert len(sim) >= 2 and len(got) == len(sim)
    for a, b in zip(sorted(sim, key=lambda r: r["class"]), sorted(got, key=lambda r: r["class"])):
        assert a["class"] == b["class"] and a["n"] == b["n"]
        assert np.hypot(a["x_m"] - b["x_m"], a["y_m"] - b["y_m"]) < 0.01
    s = json.loads((out / "summary.json").read_text())
    assert s["frames"] == 200 and s["robot"]["frames_without_scan"] == 0 and s["robot"]["scans_mapped"] == 200
    assert (out / "map.yaml").exists() and (out / "goals.csv").read_text().startswith("frame,t_s,status")
    # the MCAP for Foxglove: the robot's pose, the grid, the landmarks in the odometry frame
    from mcap.reader import make_reader

    with open(tmp_path / "replay.mcap", "rb") as fh:
        counts = make_reader(fh).get_summary().statistics.channel_message_counts
    with open(tmp_path / "replay.mcap", "rb") as fh:
        topics = {ch.id: ch.topic for ch in make_reader(fh).get_summary().channels.values()}
    by_topic = {topics[k]: v for k, v in counts.items()}
    assert by_topic["/tf"] == 199 and by_topic["/hybridfocus/map"] >= 30 and by_topic["/hybridfocus/landmarks"] >= 2
    page = (out / "report.html").read_text()
    assert "id='map'" in page and all(f"{r['class']} #" in page for r in got)  # the map and its landmarks in the report
    # the grid agrees with the simulator's
    g1, g2 = read_map_pgm_yaml(turtlebot_bag / "sim" / "map.yaml"), read_map_pgm_yaml(out / "map.yaml")
    occ1 = g1.cell_centre_xy_m(*np.nonzero(g1.states() == CELL_OCCUPIED))
    assert np.mean(g2.state_at(occ1) == CELL_OCCUPIED) > 0.95


def test_detections_from_beside_the_loop_are_placed_at_their_own_time(turtlebot_bag, tmp_path):
    # the worker's boxes are one frame old when they arrive: moved by the ego-motion estimate they
    # put the motorcycle 6 cm off; placed with their own image's pose and scan they stay within 2 cm
    # (not exactly the inline run's: the last frame's request is never collected, and the checks
    # before a new target run inline, on other frames)
    out = tmp_path / "beside"
    assert run_cli("run", turtlebot_bag / "tb.bag", "--scan", "/scan", "--odom", "/odom", "--hfov-deg", "62.2",
                   "--focus", "hybrid", "--detect-every", "1", "--detect-beside", "--map-classes", "cat,cup,motorcycle,person",
                   "--no-video", "--no-report", "--out", out) == 0
    sim = json.loads((turtlebot_bag / "sim" / "landmarks.json").read_text())
    got = json.loads((out / "landmarks.json").read_text())
    assert sorted(r["class"] for r in got) == sorted(r["class"] for r in sim)
    for a in sim:
        d = min(np.hypot(a["x_m"] - b["x_m"], a["y_m"] - b["y_m"]) for b in got if b["class"] == a["class"])
        assert d < 0.02, (a, got)


def test_the_overlay_of_a_bag_plays_at_the_bag_s_frame_rate(turtlebot_bag, tmp_path):
    from hybridfocus.io import open_source, read_focus_csv

    out = tmp_path / "o"
    assert run_cli("run", turtlebot_bag / "tb.bag", "--focus", "bottom-up", "--max-frames", "14", "--refine-samples", "2000",
                   "--out", out) == 0
    t = read_focus_csv(out / "focus.csv")["t_s"]
    rate = (len(t) - 1) / (t[-1] - t[0])
    with open_source(out / "overlay.mp4") as src:
        frames = sum(1 for _ in src)
        assert src.nominal_fps == pytest.approx(rate, rel=0.01)  # 30 frames/s whatever the bag's, before
    assert frames == 14


def test_an_overlay_without_a_known_rate_waits_for_the_stamps_of_its_first_frames():
    from hybridfocus.cli._runner import _OverlayVideo

    class Rec:
        made = []

        def __init__(self, path, fps):
            self.fps, self.frames, self.closed = fps, [], False
            Rec.made.append(self)

        def write(self, image):
            self.frames.append(int(image[0, 0, 0]))

        def close(self):
            self.closed = True

    img = [np.full((4, 4, 3), i, np.uint8) for i in range(25)]
    v = _OverlayVideo(Rec, "x.mp4", None)
    for i in range(25):
        v.write(img[i], 100.0 + i / 7.5)
    v.close()
    (w,) = Rec.made
    assert w.fps == pytest.approx(7.5) and w.frames == list(range(25)) and w.closed
    Rec.made = []
    short = _OverlayVideo(Rec, "y.mp4", None)  # fewer frames than the probe: the rate of those, at the close
    for i in range(3):
        short.write(img[i], i * 0.5)
    short.close()
    assert Rec.made[0].fps == pytest.approx(2.0) and Rec.made[0].frames == [0, 1, 2]
    Rec.made = []
    one = _OverlayVideo(Rec, "z.mp4", None)
    one.write(img[0], 1.0)
    one.close()
    assert Rec.made[0].fps == 30.0 and Rec.made[0].frames == [0]
    Rec.made = []
    known = _OverlayVideo(Rec, "k.mp4", 12.0)  # a video file's rate: opened at once, nothing held
    known.write(img[0], 0.0)
    assert Rec.made[0].fps == 12.0 and Rec.made[0].frames == [0]
