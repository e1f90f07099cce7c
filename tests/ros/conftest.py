"""A real ROS 1 master on loopback for the ROS 1 tests (module scope: one roscore per file)."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import time

import pytest


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def free_port():
    """A function giving a TCP port nobody listens on (loopback)."""
    return _free_port


@pytest.fixture(scope="module")
def ros_env(tmp_path_factory):
    roscore = shutil.which("roscore")
    assert roscore, "roscore is not installed: apt install ros-core python3-rospy (make test does it where it can)"
    home = tmp_path_factory.mktemp("ros_home")
    port = _free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1", ROS_HOME=str(home),
               ROS_LOG_DIR=str(home / "log"), PYTHONUNBUFFERED="1")
    env.pop("ROS_HOSTNAME", None)
    err = open(home / "roscore.err", "w+")
    proc = subprocess.Popen([roscore, "-p", str(port)], env=env, stdout=subprocess.DEVNULL, stderr=err)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                    break
            except OSError:
                assert proc.poll() is None, f"roscore exited: {(home / 'roscore.err').read_text()[-2000:]}"
                time.sleep(0.2)
        time.sleep(1.0)  # rosout and the parameter server come up after the port opens
        yield env
    finally:
        proc.terminate()
        proc.wait(timeout=20)
        err.close()
