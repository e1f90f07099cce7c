"""The shipped ROS package's files that no test machine can run: the ROS 2 launch file (no ROS 2
`launch` here) and the RViz config (no display). Checked against what they drive: the launch
file's command line is parsed by ``hybridfocus ros2``'s own parser, with the parameters it sets
being options; every topic the RViz config shows is one the node publishes, with its type."""

from __future__ import annotations

import sys
import types

import pytest
import yaml

from hybridfocus.cli import build_parser
from hybridfocus.cli._ros1 import parameter_options
from hybridfocus.ros import ROS_PACKAGE_DIR

PKG = ROS_PACKAGE_DIR / "hybridfocus_ros"


class _Recorded:
    """What a `launch` class was built with (the ROS 2 `launch` package is not installable here)."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _launch_modules(monkeypatch):
    class LaunchConfiguration(_Recorded):
        pass

    mods = {"launch": types.ModuleType("launch"), "launch.actions": types.ModuleType("launch.actions"),
            "launch.substitutions": types.ModuleType("launch.substitutions")}
    mods["launch"].LaunchDescription = type("LaunchDescription", (_Recorded,), {})
    mods["launch.actions"].DeclareLaunchArgument = type("DeclareLaunchArgument", (_Recorded,), {})
    mods["launch.actions"].ExecuteProcess = type("ExecuteProcess", (_Recorded,), {})
    mods["launch.substitutions"].LaunchConfiguration = LaunchConfiguration
    for name, mod in mods.items():
        monkeypatch.setitem(sys.modules, name, mod)
    return LaunchConfiguration


def test_ros2_launch_command_is_one_the_node_accepts_with_its_defaults(monkeypatch):
    config_cls = _launch_modules(monkeypatch)
    ns: dict = {}
    exec(compile((PKG / "launch" / "curiosity_launch.py").read_text(), "curiosity_launch.py", "exec"), ns)
    desc = ns["generate_launch_description"]()
    entities = desc.args[0]
    defaults = {e.args[0]: e.kwargs["default_value"] for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    (proc,) = [e for e in entities if type(e).__name__ == "ExecuteProcess"]

    def resolve(part):
        if isinstance(part, config_cls):
            return defaults[part.args[0]]
        if isinstance(part, list):  # a list of substitutions concatenates
            return "".join(resolve(p) for p in part)
        return part

    cmd = [resolve(p) for p in proc.kwargs["cmd"]]
    assert cmd[:2] == ["hybridfocus", "ros2"]
    args = build_parser().parse_args(cmd[1:])
    assert args.command == "ros2" and args.image == defaults["image"] and args.scan == defaults["scan"]
    # everything after --ros-args goes to rclpy: each -p name:=value must name one of the node's parameters
    params = dict(a.split(":=", 1) for a in args.ros_args if ":=" in a)
    assert params and set(params) <= set(parameter_options(args)), params
    assert params["gate_z"] == "4.0" and float(params["gate_z"]) >= 0


ROS1_TYPES = {"~focus": "geometry_msgs/PointStamped", "~perplexity": "sensor_msgs/Image", "~overlay": "sensor_msgs/Image",
              "~goal": "geometry_msgs/PoseStamped", "~map": "nav_msgs/OccupancyGrid", "~landmarks": "visualization_msgs/MarkerArray"}
RVIZ_TYPES = {"rviz/Map": "nav_msgs/OccupancyGrid", "rviz/MarkerArray": "visualization_msgs/MarkerArray",
              "rviz/Pose": "geometry_msgs/PoseStamped", "rviz/Image": "sensor_msgs/Image", "rviz/LaserScan": "sensor_msgs/LaserScan"}


def test_rviz_config_shows_what_the_node_publishes():
    cfg = yaml.safe_load((PKG / "rviz" / "hybridfocus.rviz").read_text())
    displays = cfg["Visualization Manager"]["Displays"]
    published = {"/hybridfocus/" + k[1:]: t for k, t in ROS1_TYPES.items()}  # the default node name
    shown = {}
    for d in displays:
        topic = d.get("Topic") or d.get("Marker Topic") or d.get("Image Topic")
        if topic is not None:
            shown[topic] = d["Class"]
    for topic, cls in shown.items():
        if topic == "/scan":
            assert cls == "rviz/LaserScan"
            continue
        assert topic in published, f"RViz shows {topic}, which the node does not publish"
        assert RVIZ_TYPES[cls] == published[topic], (topic, cls)
    # the camera overlay, the map, the landmarks and the goal (the list)
    assert {"/hybridfocus/overlay", "/hybridfocus/map", "/hybridfocus/landmarks", "/hybridfocus/goal"} <= set(shown)
    assert cfg["Visualization Manager"]["Global Options"]["Fixed Frame"] in ("odom", "map")


@pytest.mark.parametrize("name", ["curiosity.launch", "curiosity_launch.py"])
def test_launch_files_ship_in_the_package(name):
    assert (PKG / "launch" / name).is_file()
