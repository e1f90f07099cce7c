"""The ROS 1 node against a real ROS master (roscore on 127.0.0.1): a client publishes a
survey, the node answers on ~focus / ~perplexity; plus converter round trips."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from hybridfocus.ros.convert import (
    CONVERTERS,
    focus_from_msg,
    focus_to_msg,
    image_to_msg,
    perplexity_from_msg,
    perplexity_to_msg,
)
from hybridfocus.types import FocusPoint, PerplexityMap

HERE = Path(__file__).parent


# ---- converters (no ROS needed): plain objects with the messages' fields
def _header():
    return SimpleNamespace(stamp=SimpleNamespace(secs=0, nsecs=0), frame_id="")


def _image():
    return SimpleNamespace(header=_header(), height=0, width=0, encoding="", is_bigendian=0, step=0, data=b"")


def _point():
    return SimpleNamespace(header=_header(), point=SimpleNamespace(x=0.0, y=0.0, z=0.0))


def test_converters_round_trip():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (7, 9, 3), dtype=np.uint8)
    to, back = CONVERTERS[("sensor_msgs/Image", "image")]
    m = to(img, 1_700_000_000_123_456_789, "cam", _image)
    assert (m.header.stamp.secs, m.header.stamp.nsecs, m.encoding) == (1_700_000_000, 123_456_789, "bgr8")
    np.testing.assert_array_equal(back(m, "m"), img)
    vals = rng.random((3, 4)).astype(np.float32)
    vals[1, 2] = np.nan
    p = PerplexityMap(vals, 32, 5_000_000_001)
    q = perplexity_from_msg(perplexity_to_msg(p, "cam", _image), 32)
    np.testing.assert_array_equal(q.values, vals)
    assert (q.stamp_ns, q.cell_size_px) == (5_000_000_001, 32)
    f = FocusPoint(np.array([12.5, 40.25]), 3.5, "bottom_up", 42)
    g = focus_from_msg(focus_to_msg(f, "cam", _point))
    np.testing.assert_array_equal(g.xy_px, f.xy_px)
    assert (g.score, g.stamp_ns) == (3.5, 42)
    with pytest.raises(ValueError, match="no focus"):
        focus_to_msg(FocusPoint(None, 0.0, "none", 1), "cam", _point)
    with pytest.raises(ValueError, match="H x W x 3 uint8"):
        image_to_msg(img[:, :, 0], 1, "cam", _image)


# ---- against a real master (the ros_env fixture: tests/ros/conftest.py)
def _run_node_and_client(env, tmp_path, node, n_frames, *, compressed=False, bad=-1, extra=(), goals=False):
    args = [sys.executable, "-m", "hybridfocus", "ros1", "--image", "/camera/image_raw", "--node-name", node,
            "--focus", "bottom-up", "--preset", "thesis", "--budget-ms", "2", "--topics", "4", "--warmup-s", "0.5", "--k-lo", "2",
            "--k-hi", "inf", *extra]
    if compressed:
        args.append("--compressed")
    node_proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = tmp_path / f"{node}.json"
    client = subprocess.run([sys.executable, str(HERE / "_ros1_client.py"), str(out), "/camera/image_raw", node,
                             str(n_frames), "1" if compressed else "0", str(bad), "1" if goals else "0"], env=env,
                            capture_output=True,
                            text=True, timeout=240)
    try:
        if not any("max-frames" in e or "max_frames" in e for e in extra):
            node_proc.send_signal(signal.SIGINT)  # as Ctrl-C: rospy shuts down, the command returns 0
        node_out, _ = node_proc.communicate(timeout=60)
    finally:
        node_proc.kill()
        node_proc.wait()
    assert client.returncode == 0, client.stderr[-3000:]
    assert node_proc.returncode == 0, node_out[-3000:]
    return json.loads(out.read_text()), node_out


def test_node_publishes_focus_and_perplexity(ros_env, tmp_path):
    n = 30
    got, log = _run_node_and_client(ros_env, tmp_path, "curious", n, bad=5)
    sent = got["sent"]
    used = [s for i, s in enumerate(sent) if i != 5]  # frame 5 has an encoding the node skips
    assert "skipping /camera/image_raw" in log and "32FC1" in log
    ppx_stamps = [p[0] for p in got["perplexity"]]
    # step t publishes frame t-1's map: every used frame but the last, in order
    assert ppx_stamps == used[:-1]
    assert all(p[1] == [6, 8] and p[2] == "32FC1" for p in got["perplexity"])
    focus = got["focus"]
    assert focus and all(0 <= x < 256 and 0 <= y < 192 and z > 0 and fid == "camera" for _, x, y, z, fid in focus)
    assert {f[0] for f in focus} <= set(used[:-1])
    hits = got["post_onset_hits"]
    assert len(hits) >= 10 and np.mean(hits) >= 0.6, hits


def test_node_on_compressed_images_stops_after_max_frames(ros_env, tmp_path):
    # --max-frames as a ROS private parameter: parameters override the options
    got, log = _run_node_and_client(ros_env, tmp_path, "curious_png", 8, compressed=True, extra=("_max_frames:=4",))
    # the node quits after 4 frames by itself: 3 maps (frames 0-2), nothing after
    assert [p[0] for p in got["perplexity"]] == got["sent"][:3]
    assert "4 frames (0 skipped, 0 dropped)" in log and "from ROS parameters: max_frames=4" in log
    # the parameters the node wrote for `rosparam get` went with it (they set the next run's options before);
    # the one the user gave stays
    params = subprocess.run(["rosparam", "list", "/curious_png"], env=ros_env, capture_output=True, text=True).stdout.split()
    assert params == ["/curious_png/max_frames"], params


def test_node_publishes_goals_toward_the_new_object(ros_env, tmp_path):
    hfov = 60.0
    got, log = _run_node_and_client(ros_env, tmp_path, "seeker", 24, goals=True,
                                    extra=("--scan", "/scan", "--odom", "/odom", "--hfov-deg", str(hfov), "--standoff-m", "0.5"))
    goals = got["goal"]
    assert goals, log[-3000:]
    f_px = 128 / np.tan(np.radians(hfov / 2))
    focus_at = {f[0]: f[1] for f in got["focus"]}
    for stamp, gx, gy, yaw, frame in goals:
        assert frame == "odom"
        # the room's wall is 2 m away everywhere: the goal is 0.5 m short of it, facing it
        assert np.hypot(gx, gy) == pytest.approx(1.5, abs=0.08)
        assert abs(np.remainder(yaw - np.arctan2(gy, gx) + np.pi, 2 * np.pi) - np.pi) < 0.05
        # in the direction the focus pixel looks (pinhole bearing, CCW from the optical axis)
        bearing = np.arctan2(128 - focus_at[stamp], f_px)
        assert abs(np.arctan2(gy, gx) - bearing) < np.radians(10)
    assert "goals" in log
    # the occupancy grid: the round room's wall, 2 m from the robot, in the odometry frame
    assert got["map"], log[-3000:]
    m = got["map"][-1]
    assert m["frame"] == "odom" and m["resolution"] == pytest.approx(0.05)
    r = np.hypot(*np.array(m["occupied_xy"]).T)
    assert len(r) > 100 and np.all(np.abs(r - 2.0) < 0.1)
    # the curious object as a landmark on that wall, where the goals point
    assert got["landmarks"], log[-3000:]
    last = got["landmarks"][-1]
    assert last["frame"] == "odom" and last["landmarks"]
    for lm in last["landmarks"]:
        assert lm["class"] == "curious" and np.hypot(lm["x_m"], lm["y_m"]) == pytest.approx(2.0, abs=0.1)
    # the overlay: the described frame, bgr8, at its stamp
    assert got["overlay"] and all(o[1] == [192, 256, 3] and o[2] == "bgr8" for o in got["overlay"])
    assert {o[0] for o in got["overlay"]} <= set(got["sent"])


def test_node_without_master_fails_clearly(tmp_path, free_port):
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{free_port()}", ROS_HOME=str(tmp_path))
    r = subprocess.run([sys.executable, "-m", "hybridfocus", "ros1", "--image", "/x"], env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "no ROS master at http://127.0.0.1:" in r.stderr


def test_scan_odom_goal_converters_round_trip():
    from hybridfocus.ros.convert import goal_to_msg, odom_to_msg, pose_from_odom, pose_from_pose_stamped, scan_from_msg, scan_to_msg
    from hybridfocus.types import LaserScan2D, Pose2D

    def vec():
        return SimpleNamespace(x=0.0, y=0.0, z=0.0)

    def quat():
        return SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0)

    scan_cls = lambda: SimpleNamespace(header=_header(), angle_min=0.0, angle_max=0.0, angle_increment=0.0,  # noqa: E731
                                       range_min=0.0, range_max=0.0, ranges=[])
    odom_cls = lambda: SimpleNamespace(header=_header(), pose=SimpleNamespace(pose=SimpleNamespace(position=vec(), orientation=quat())))  # noqa: E731
    pose_cls = lambda: SimpleNamespace(header=_header(), pose=SimpleNamespace(position=vec(), orientation=quat()))  # noqa: E731
    s = LaserScan2D(np.array([1.0, np.inf, 2.5], np.float32), -0.5, 0.25, 0.1, 8.0, 77)
    t = scan_from_msg(scan_to_msg(s, "laser", scan_cls))
    np.testing.assert_array_equal(t.ranges_m, s.ranges_m)
    assert (t.angle_min_rad, t.angle_increment_rad, t.stamp_ns) == (-0.5, 0.25, 77)
    for yaw in (0.0, 1.0, -2.5, 3.1):
        p = Pose2D(1.5, -2.0, yaw)
        for q in (pose_from_odom(odom_to_msg(p, 5, "odom", odom_cls)), pose_from_pose_stamped(goal_to_msg(p, 5, "map", pose_cls))):
            assert (q.x_m, q.y_m) == (1.5, -2.0) and q.yaw_rad == pytest.approx(yaw)
    assert set(CONVERTERS) >= {("sensor_msgs/LaserScan", "scan"), ("nav_msgs/Odometry", "pose"), ("geometry_msgs/PoseStamped", "goal")}


def test_both_node_commands_default_to_the_same_focus_mode():
    from hybridfocus.cli import build_parser
    from hybridfocus.cli._run import _check_args, detector_available

    modes = set()
    for command in ("run", "ros1", "ros2"):
        argv = [command, "in.mp4", "--out", "o"] if command == "run" else [command, "--image", "/x"]
        args = build_parser().parse_args(argv)
        _check_args(args)
        modes.add(args.focus)
    assert modes == {"hybrid" if detector_available() else "bottom-up"}


def test_node_under_load_drops_frames_keeps_latency_bounded_and_picks_up_a_returning_publisher(ros_env, tmp_path):
    """Frames at 60 Hz while the loop runs far slower: the newest frame wins, the latency stays
    bounded, drops are counted on /diagnostics; a publisher that dies and comes back is heard."""
    node = "loaded"
    args = [sys.executable, "-m", "hybridfocus", "ros1", "--image", "/camera/image_raw", "--node-name", node,
            "--focus", "bottom-up", "--refine-samples", "1200000"]
    node_proc = subprocess.Popen(args, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    runs = []
    try:
        for k, seconds in enumerate((6.0, 3.0)):  # the first publisher dies, a second one comes
            out = tmp_path / f"load{k}.json"
            c = subprocess.run([sys.executable, str(HERE / "_ros1_load_client.py"), str(out), "/camera/image_raw", node,
                                str(seconds), "60"], env=ros_env, capture_output=True, text=True, timeout=180)
            assert c.returncode == 0, c.stderr[-3000:]
            runs.append(json.loads(out.read_text()))
        node_proc.send_signal(signal.SIGINT)
        log, _ = node_proc.communicate(timeout=60)
    finally:
        node_proc.kill()
        node_proc.wait()
    first, second = runs
    assert first["rate_hz_sent"] > 40
    arrivals = np.array([r for _, r in first["perplexity"]], dtype=np.int64)
    assert len(arrivals) > 20
    period_ms = float(np.median(np.diff(arrivals))) * 1e-6
    assert period_ms > 1.5 * 1000 / first["rate_hz_sent"], "the loop was not slower than the camera: nothing was tested"
    # latency from the described image's stamp to the map's arrival, after the first second. A map
    # describes the frame taken at the start of the loop's previous iteration, so it arrives two
    # iterations after that frame was grabbed: what is left over (`wait`) is how long the frame
    # waited before the loop took it -- under a loop period when the newest frame wins, a period
    # or more per frame queued. Measured against the iterations' own durations, not their median,
    # so that a loaded machine's jitter is not taken for a queue.
    skip = len(arrivals) // 5
    lat_ms = np.array([(r - s) * 1e-6 for s, r in first["perplexity"]])[skip:]
    arr_ms = arrivals[skip:] * 1e-6
    wait_ms = lat_ms[2:] - (arr_ms[2:] - arr_ms[:-2])
    assert np.percentile(wait_ms, 90) < period_ms, (np.percentile(wait_ms, 90), period_ms)
    assert lat_ms.max() < 6 * period_ms, (lat_ms.max(), period_ms)
    # drops are counted and published; a WARN when most frames are dropped
    diag = first["diagnostics"]
    assert diag, log[-2000:]
    last = diag[-1]["values"]
    assert int(last["frames dropped"]) > 0 and int(last["frames processed"]) > 0
    assert any(d["level"] == 1 for d in diag), [(d["level"], d["message"]) for d in diag]
    # the second publisher is picked up
    assert len(second["perplexity"]) > 10
    m = [line for line in log.splitlines() if "frames (0 skipped," in line]
    assert m and int(m[-1].split("skipped, ")[1].split(" dropped")[0]) > 0, log[-2000:]


def test_map_and_landmark_converters_round_trip():
    from hybridfocus.mapping import OccupancyGrid
    from hybridfocus.ros.convert import grid_from_msg, grid_to_msg, landmarks_from_markers, landmarks_to_markers

    vec = lambda: SimpleNamespace(x=0.0, y=0.0, z=0.0)  # noqa: E731
    quat = lambda: SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0)  # noqa: E731
    grid_cls = lambda: SimpleNamespace(header=_header(), info=SimpleNamespace(  # noqa: E731
        resolution=0.0, width=0, height=0, origin=SimpleNamespace(position=vec(), orientation=quat())), data=[])
    lo = np.zeros((3, 5), np.float32)
    lo[0, 4], lo[2, 0] = 5.0, -5.0  # occupied at row 0 (the origin's row), free at the top left
    g = OccupancyGrid(lo, 0.1, (-1.0, 2.0))
    m = grid_to_msg(g, 7, "odom", grid_cls)
    assert (m.info.width, m.info.height, m.header.frame_id) == (5, 3, "odom")
    assert m.data[4] == 100 and m.data[10] == 0 and m.data[0] == -1  # row-major from the origin cell
    st, res, origin = grid_from_msg(m)
    np.testing.assert_array_equal(st, g.states())
    assert (res, origin) == (0.1, (-1.0, 2.0))
    marker = lambda: SimpleNamespace(header=_header(), ns="", id=0, type=0, action=0, text="",  # noqa: E731
                                     pose=SimpleNamespace(position=vec(), orientation=quat()), scale=vec(),
                                     color=SimpleNamespace(r=0.0, g=0.0, b=0.0, a=0.0))
    lms = [{"class": "traffic light", "x_m": 1.5, "y_m": -2.0, "n": 4}, {"class": "curious", "x_m": 0.0, "y_m": 3.0, "n": 1}]
    arr = landmarks_to_markers(lms, 9, "map", lambda: SimpleNamespace(markers=[]), marker)
    assert arr.markers[0].action == 3 and len(arr.markers) == 5  # DELETEALL, then a sphere and a label each
    assert {mk.type for mk in arr.markers[1:]} == {2, 9} and len({mk.id for mk in arr.markers[1:]}) == 4
    assert landmarks_from_markers(arr) == lms
    assert set(CONVERTERS) >= {("nav_msgs/OccupancyGrid", "map"), ("visualization_msgs/MarkerArray", "landmarks")}
