#!/usr/bin/env bash
# System packages the ROS 1 tests need (Debian 12 / Ubuntu): a ROS master and rospy with the
# sensor_msgs, geometry_msgs and std_msgs messages. Installs them with apt when it can (root, or
# passwordless sudo); otherwise says what to install. Never fails the build by itself: without
# them the ROS tests fail with the same hint.
set -u
PKGS="ros-core python3-rospy python3-sensor-msgs python3-geometry-msgs python3-std-msgs python3-nav-msgs python3-diagnostic-msgs python3-visualization-msgs python3-tf2-msgs"
if command -v roscore >/dev/null 2>&1 && [ -d /usr/lib/python3/dist-packages/sensor_msgs ] \
    && [ -d /usr/lib/python3/dist-packages/geometry_msgs ] && [ -d /usr/lib/python3/dist-packages/nav_msgs ] \
    && [ -d /usr/lib/python3/dist-packages/diagnostic_msgs ] && [ -d /usr/lib/python3/dist-packages/visualization_msgs ] \
    && [ -d /usr/lib/python3/dist-packages/tf2_msgs ]; then
    exit 0
fi
. "$(dirname "$0")/_apt.sh"
apt_install install_ros1 $PKGS
exit 0
