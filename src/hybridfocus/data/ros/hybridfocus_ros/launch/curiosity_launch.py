"""The hybridfocus curiosity node on ROS 2: `ros2 launch curiosity_launch.py image:=/camera/image_raw`.

Every option of `hybridfocus ros2` is a parameter of the same name with underscores (docs/ros.md);
set them with `parameters`. The node is the Python package's console script, run as a process.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration


def generate_launch_description() -> LaunchDescription:
    args = {"image": "/camera/image_raw", "scan": "/scan", "odom": "/odom", "hfov_deg": "62.2", "focus": "hybrid",
            "gate_z": "4.0", "node_name": "hybridfocus"}
    decl = [DeclareLaunchArgument(k, default_value=v) for k, v in args.items()]
    c = {k: LaunchConfiguration(k) for k in args}
    node = ExecuteProcess(
        cmd=["hybridfocus", "ros2", "--image", c["image"], "--scan", c["scan"], "--odom", c["odom"], "--hfov-deg", c["hfov_deg"],
             "--node-name", c["node_name"], "--ros-args", "-p", ["focus:=", c["focus"]], "-p", ["gate_z:=", c["gate_z"]]],
        output="screen")
    return LaunchDescription([*decl, node])
