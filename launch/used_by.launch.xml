<?xml version="1.0"?>
<!--
  The whole used-by loop in one command: the virtual gyro, a library's attitude filter on its
  measured IMU (estimator) and truth_monitor scoring the filter's output against the exact truth:
    ros2 launch quat_ref_node used_by.launch.xml
    ros2 launch quat_ref_node used_by.launch.xml estimator:=madgwick namespace:=sim \
        clock_mode:=sim params_file:=/path/to/my_imu.yaml
  It includes virtual_gyro.launch.xml (whose arguments, params_file, clock_mode, rate_multiplier
  and use_sim_time, it takes as they are) with truth_monitor on the estimator's output.
  ros2 launch -s quat_ref_node used_by.launch.xml lists the arguments.
-->
<launch>
  <arg name="estimator" default="vqf"
       description="the library filter the estimator node runs (docs/estimators.md)">
    <choice value="vqf"/>
    <choice value="fusion"/>
    <choice value="madgwick"/>
    <choice value="mahony"/>
    <choice value="ekf"/>
    <choice value="gtsam"/>
  </arg>
  <arg name="namespace" default=""
       description="ROS namespace of the three nodes and of their relative topics (empty: the root namespace)"/>

  <include file="$(find-pkg-share quat_ref_node)/launch/virtual_gyro.launch.xml">
    <arg name="namespace" value="$(var namespace)"/>
    <arg name="truth_monitor" value="true"/>
    <arg name="estimate_topic" value="estimate/imu"/>
    <arg name="estimate_type" value="imu"/>
  </include>
  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <node pkg="quat_ref_node" exec="estimator" name="estimator" output="screen">
      <param name="estimator" value="$(var estimator)"/>
    </node>
  </group>
</launch>
