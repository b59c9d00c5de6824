<?xml version="1.0"?>
<!-- Just enough of a ROS 1 package for roslaunch to find the node: put the folder above this one on
     ROS_PACKAGE_PATH (risknav.ros.launch.ROS1_PACKAGE_PATH), then: roslaunch risknav node.launch -->
<package format="2">
  <name>risknav</name>
  <version>0.1.0</version>
  <description>risknav's robot-side node (risknav ros1 node), for roslaunch.</description>
  <maintainer email="risknav@localhost">risknav</maintainer>
  <license>MIT</license>
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
</package>
