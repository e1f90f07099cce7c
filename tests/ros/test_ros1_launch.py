"""The shipped ROS 1 package: `roslaunch hybridfocus_ros curiosity.launch` against a real roscore
starts the node with the launch file's parameters, and it answers a client."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from hybridfocus.ros import ROS_PACKAGE_DIR

HERE = Path(__file__).parent


def test_roslaunch_starts_the_node_with_its_parameters(ros_env, tmp_path):
    env = dict(ros_env, ROS_PACKAGE_PATH=f"{ROS_PACKAGE_DIR}:{ros_env.get('ROS_PACKAGE_PATH', '')}",
               HYBRIDFOCUS_PYTHON=sys.executable)
    assert (ROS_PACKAGE_DIR / "hybridfocus_ros" / "rviz" / "hybridfocus.rviz").is_file()
    launch = subprocess.Popen(
        ["roslaunch", "--wait", "hybridfocus_ros", "curiosity.launch", "image:=/camera/image_raw", "node_name:=launched",
         "focus:=bottom-up", "gate_z:=4.5", "hfov_deg:=60",
         "extra_args:=--budget-ms 2 --topics 4 --warmup-s 0.5 --max-frames 14"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = tmp_path / "got.json"
    try:
        client = subprocess.run([sys.executable, str(HERE / "_ros1_client.py"), str(out), "/camera/image_raw", "launched",
                                 "20", "0", "-1", "1"], env=env, capture_output=True, text=True, timeout=240)
        log, _ = launch.communicate(timeout=90)  # the node stops after 14 frames; required="true" ends roslaunch
    finally:
        launch.kill()
        launch.wait()
    assert client.returncode == 0, client.stderr[-3000:]
    got = json.loads(out.read_text())
    assert "from ROS parameters:" in log and "gate_z=4.5" in log and "focus='bottom-up'" in log, log[-3000:]
    assert len(got["perplexity"]) == 13, log[-3000:]  # 14 frames: 13 maps, then the node is gone
    assert got["map"] and got["map"][-1]["frame"] == "odom"
    assert "14 frames" in log
