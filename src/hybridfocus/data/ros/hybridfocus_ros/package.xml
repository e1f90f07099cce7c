<?xml version="1.0"?>
<package format="2">
  <name>hybridfocus_ros</name>
  <version>0.1.0</version>
  <description>Launch files and an RViz configuration for the hybridfocus curiosity node
    (the node itself is the Python package hybridfocus: `hybridfocus ros1` / `hybridfocus ros2`).</description>
  <maintainer email="hybridfocus@example.org">hybridfocus</maintainer>
  <license>MIT</license>
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
</package>
