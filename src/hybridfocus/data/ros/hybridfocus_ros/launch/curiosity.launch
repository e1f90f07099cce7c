<!-- The hybridfocus curiosity node (ROS 1). With a LiDAR and odometry it also publishes the map,
     the landmarks and navigation goals. Every option of `hybridfocus ros1` is a private parameter
     of the same name with underscores (docs/ros.md): set them here with <param>, or pass
     extra_args. Usage:
       export ROS_PACKAGE_PATH=$(python3 -c 'import hybridfocus.ros as r; print(r.ROS_PACKAGE_DIR)'):$ROS_PACKAGE_PATH
       roslaunch hybridfocus_ros curiosity.launch image:=/camera/rgb/image_raw hfov_deg:=62.2 -->
<launch>
  <arg name="image" default="/camera/image_raw"/>
  <arg name="scan" default="/scan"/>
  <arg name="odom" default="/odom"/>
  <arg name="hfov_deg" default="62.2"/>
  <arg name="focus" default="hybrid"/>
  <arg name="gate_z" default="4.0"/>
  <arg name="standoff_m" default="0.5"/>
  <arg name="node_name" default="hybridfocus"/>
  <arg name="extra_args" default=""/>
  <node pkg="hybridfocus_ros" type="curiosity_node" name="$(arg node_name)" output="screen" required="true"
        args="--image $(arg image) --scan $(arg scan) --odom $(arg odom) --hfov-deg $(arg hfov_deg) $(arg extra_args)">
    <param name="focus" value="$(arg focus)"/>
    <param name="gate_z" value="$(arg gate_z)"/>
    <param name="standoff_m" value="$(arg standoff_m)"/>
  </node>
</launch>
