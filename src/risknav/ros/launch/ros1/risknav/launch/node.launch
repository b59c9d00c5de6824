<?xml version="1.0"?>
<!-- ROS 1 launch file: the risknav node on a robot (TurtleBot3 defaults; see docs/ros.md).
     export ROS_PACKAGE_PATH=$(python -c "import risknav.ros.launch as l; print(l.ROS1_PACKAGE_PATH)"):$ROS_PACKAGE_PATH
     roslaunch risknav node.launch policy:=pretrained:crowd
     Each argument becomes the node's private parameter of the same name (which wins over its option);
     the topics are remapped. The defaults equal risknav.ros.launch.LAUNCH_ARGUMENTS (a test checks). -->
<launch>
  <arg name="policy" default="pretrained:k1"/>
  <arg name="scan_period_s" default="0.2"/>
  <arg name="scan_timeout_s" default="0.5"/>
  <arg name="odom_timeout_s" default="0.5"/>
  <arg name="goal_tolerance_m" default="0.2"/>
  <arg name="odom_frame" default="odom"/>
  <arg name="scan_topic" default="/scan"/>
  <arg name="odom_topic" default="/odom"/>
  <arg name="goal_topic" default="/goal_pose"/>
  <arg name="cmd_vel_topic" default="/cmd_vel"/>
  <node pkg="risknav" type="risknav_node" name="risknav_node" output="screen" required="true">
    <param name="policy" type="str" value="$(arg policy)"/>
    <param name="scan_period_s" type="double" value="$(arg scan_period_s)"/>
    <param name="scan_timeout_s" type="double" value="$(arg scan_timeout_s)"/>
    <param name="odom_timeout_s" type="double" value="$(arg odom_timeout_s)"/>
    <param name="goal_tolerance_m" type="double" value="$(arg goal_tolerance_m)"/>
    <param name="odom_frame" type="str" value="$(arg odom_frame)"/>
    <remap from="/scan" to="$(arg scan_topic)"/>
    <remap from="/odom" to="$(arg odom_topic)"/>
    <remap from="/goal_pose" to="$(arg goal_topic)"/>
    <remap from="/cmd_vel" to="$(arg cmd_vel_topic)"/>
  </node>
</launch>
