#!/usr/bin/env bash
# System packages the ROS 1 tests need (Debian 12 / Ubuntu): a ROS master and rospy with the
# sensor_msgs, geometry_msgs and std_msgs messages. Installs them with apt when it can (root, or
# passwordless sudo); otherwise says what to install. Never fails the build by itself: without
# them the ROS tests fail with the same hint.
set -u
PKGS="ros-core python3-rospy python3-sensor-msgs python3-geometry-msgs python3-std-msgs python3-nav-msgs python3-diagnostic-msgs"
if command -v roscore >/dev/null 2>&1 && [ -d /usr/lib/python3/dist-packages/sensor_msgs ] \
    && [ -d /usr/lib/python3/dist-packages/geometry_msgs ] && [ -d /usr/lib/python3/dist-packages/nav_msgs ] \
    && [ -d /usr/lib/python3/dist-packages/diagnostic_msgs ]; then
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "install_ros1: no apt-get here; install ROS 1 (roscore, rospy, sensor_msgs, geometry_msgs) for the ROS tests" >&2
    exit 0
fi
SUDO=""
if [ "$(id -u)" != "0" ]; then
    if sudo -n true 2>/dev/null; then SUDO="sudo -n"; else
        echo "install_ros1: run as root or: sudo apt-get install -y $PKGS" >&2
        exit 0
    fi
fi
echo "install_ros1: apt-get install $PKGS"
if ! $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $PKGS >/dev/null; then
    $SUDO apt-get update -qq || true
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $PKGS >/dev/null \
        || echo "install_ros1: apt-get install failed; the ROS tests will fail" >&2
fi
exit 0
