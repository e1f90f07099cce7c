"""The ROS 2 node (rclpy wheels, in the ROS 2 environment .venv-ros2 that make test builds):
a client publishes a survey on loopback only, the node answers on ~/focus, ~/perplexity and
~/goal."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).parent
ROOT = HERE.parents[1]


@pytest.fixture(scope="module")
def ros2_env():
    py = Path(os.environ.get("HYBRIDFOCUS_ROS2_PYTHON", ROOT / ".venv-ros2" / "bin" / "python"))
    assert py.exists(), (f"no ROS 2 environment at {py}: `make test` builds it (python -m venv .venv-ros2 && "
                         ".venv-ros2/bin/pip install -e '.[ros2]'), or set HYBRIDFOCUS_ROS2_PYTHON")
    # loopback only, a domain of its own so that parallel runs do not hear each other
    env = dict(os.environ, ROS_LOCALHOST_ONLY="1", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(random.Random(os.getpid()).randrange(1, 100)), PYTHONUNBUFFERED="1")
    for k in ("ROS_MASTER_URI", "ROS_STATIC_PEERS"):
        env.pop(k, None)
    return py, env


def _run(py, env, tmp_path, node, n_frames, *, goals=False, extra=()):
    args = [str(py), "-m", "hybridfocus", "ros2", "--image", "/camera/image_raw", "--node-name", node, "--focus",
            "bottom-up", "--preset", "thesis", "--budget-ms", "2", "--topics", "4", "--warmup-s", "0.5", "--k-lo", "2", "--k-hi", "inf", "--reliable", *extra]
    node_proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = tmp_path / f"{node}.json"
    try:
        client = subprocess.run([str(py), str(HERE / "_ros2_client.py"), str(out), "/camera/image_raw", node,
                                 str(n_frames), "1" if goals else "0"], env=env, capture_output=True, text=True, timeout=240)
        if not any("max-frames" in e or "max_frames" in e for e in extra):
            node_proc.send_signal(signal.SIGINT)
        try:
            node_out, _ = node_proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:  # the stacks of the node that did not stop, for the report
            node_proc.send_signal(signal.SIGUSR1)
            try:
                node_out, _ = node_proc.communicate(timeout=10)
            except subprocess.TimeoutExpired as exc:
                node_out = exc.output.decode(errors="replace") if isinstance(exc.output, bytes) else (exc.output or "")
            pytest.fail(f"the node did not stop within 60 s of SIGINT; its output and stacks:\n{node_out[-8000:]}")
    finally:
        node_proc.kill()
        node_proc.wait()
    assert client.returncode == 0, client.stderr[-3000:]
    assert node_proc.returncode == 0, node_out[-3000:]
    return json.loads(out.read_text()), node_out


def test_ros2_node_publishes_focus_perplexity_and_goals(ros2_env, tmp_path):
    py, env = ros2_env
    hfov = 60.0
    got, log = _run(py, env, tmp_path, "curious2", 20, goals=True,
                    extra=("--scan", "/scan", "--odom", "/odom", "--hfov-deg", str(hfov)))
    sent = got["sent"]
    pp = [p[0] for p in got["perplexity"]]
    # a frame sent while discovery completes may be lost; after that (reliable QoS, lock-step)
    # every frame is answered with the previous frame's map, in order
    k = sent.index(pp[0])
    assert k <= 2 and pp == sent[k:-1], log[-2000:]
    assert all(p[1] == [6, 8] and p[2] == "32FC1" for p in got["perplexity"])
    assert got["focus"] and {f[0] for f in got["focus"]} <= set(sent[:-1])
    assert all(0 <= f[1] < 256 and 0 <= f[2] < 192 and f[4] == "camera" for f in got["focus"])
    assert got["goal"], log[-2000:]
    f_px = 128 / np.tan(np.radians(hfov / 2))
    focus_at = {f[0]: f[1] for f in got["focus"]}
    for stamp, gx, gy, _yaw, frame in got["goal"]:
        assert frame == "odom" and np.hypot(gx, gy) == pytest.approx(1.5, abs=0.08)
        assert abs(np.arctan2(gy, gx) - np.arctan2(128 - focus_at[stamp], f_px)) < np.radians(10)
    assert f"{len(pp) + 1} frames (0 skipped, 0 dropped)" in log
    # the grid of the round room and the curious object on its wall
    assert got["map"] and got["map"][-1]["frame"] == "odom" and got["map"][-1]["occupied"] > 100, log[-2000:]
    assert got["landmarks"] and got["landmarks"][-1], got.get("landmarks_error", log[-2000:])
    assert all(lm["class"] == "curious" and np.hypot(lm["x_m"], lm["y_m"]) == pytest.approx(2.0, abs=0.1)
               for lm in got["landmarks"][-1])
    # the node's diagnostics (one a second): frames processed, nothing dropped in lock-step
    assert got["diagnostics"], got.get("diagnostics_error", log[-2000:])
    assert int(got["diagnostics"][-1]["frames processed"]) > 0 and got["diagnostics"][-1]["frames dropped"] == "0"


def test_ros2_node_stops_after_max_frames(ros2_env, tmp_path):
    py, env = ros2_env
    # --max-frames as a ROS 2 parameter (-p): declared parameters override the options
    got, log = _run(py, env, tmp_path, "curious2_max", 8, extra=("--ros-args", "-p", "max_frames:=4"))
    pp, sent = [p[0] for p in got["perplexity"]], got["sent"]
    k = sent.index(pp[0])
    assert k <= 2 and pp == sent[k : k + 3]  # 4 frames taken: 3 maps, then the node is gone
    assert "4 frames (0 skipped, 0 dropped)" in log and "from ROS parameters: max_frames=4" in log


def test_ctrl_c_during_the_warm_up_stops_the_node_at_once(ros2_env, tmp_path):
    # rclpy's own SIGINT handler only marked the context shut down: the warm-up went on (~16 s) and
    # the node then failed to create its publishers, with a traceback
    import time

    py, env = ros2_env
    env = dict(env, NUMBA_CACHE_DIR=str(tmp_path / "numba"))  # an empty kernel cache: a warm-up of many seconds
    proc = subprocess.Popen([str(py), "-m", "hybridfocus", "ros2", "--image", "/camera/image_raw", "--node-name", "warm",
                             "--focus", "bottom-up"], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(4.0)
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        out, _ = proc.communicate(timeout=30)
        took = time.monotonic() - t0
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode in (0, 130) and "Traceback" not in out and "Exception ignored" not in out, out[-3000:]
    assert took < 5.0, (took, out[-2000:])
    # an interrupt inside the kernels' compiler came out as numba's error or an "Exception ignored" report
    assert "interrupted during the warm-up" in out or "stopped before the node started listening" in out, out[-2000:]
