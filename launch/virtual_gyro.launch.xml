<?xml version="1.0"?>
<!--
  The virtual gyro, and optionally a truth_monitor beside it, on a ROS 2 Jazzy install:
    ros2 launch quat_ref_node virtual_gyro.launch.xml
    ros2 launch quat_ref_node virtual_gyro.launch.xml namespace:=sim clock_mode:=sim \
        rate_multiplier:=10.0 use_sim_time:=true truth_monitor:=true estimate_topic:=/ekf/pose \
        estimate_type:=pose_stamped
  ros2 launch -s quat_ref_node virtual_gyro.launch.xml lists the arguments.
-->
<launch>
  <arg name="params_file" default="$(find-pkg-share quat_ref_node)/config/quat_ref.yaml"
       description="virtual_gyro's params file: the model, dt, gravity, frames (the package's config/ holds the presets)"/>
  <arg name="namespace" default=""
       description="ROS namespace of both nodes and of their relative topics (empty: the root namespace)"/>
  <arg name="clock_mode" default="wall"
       description="wall: publish each tick at its instant on a steady clock; sim: stamps from 0 and /clock carries the model time; ros: follow another node's /clock (needs use_sim_time:=true), ticks on the dt grid of that clock">
    <choice value="wall"/>
    <choice value="sim"/>
    <choice value="ros"/>
  </arg>
  <arg name="rate_multiplier" default="1.0"
       description="sim mode: speed relative to real time, a float; 0.0 = as fast as possible"/>
  <arg name="use_sim_time" default="false"
       description="true: every node of this launch follows /clock (with clock_mode:=sim, the virtual gyro's model time; with clock_mode:=ros, a simulator's or a bag's); not with clock_mode:=wall">
    <choice value="true"/>
    <choice value="false"/>
  </arg>
  <arg name="truth_monitor" default="false"
       description="true: also start truth_monitor, which compares estimate_topic with the exact truth">
    <choice value="true"/>
    <choice value="false"/>
  </arg>
  <arg name="estimate_topic" default="estimate"
       description="truth_monitor: the estimator's orientation topic (relative names follow the namespace)"/>
  <arg name="estimate_type" default="quaternion_stamped"
       description="truth_monitor: message type of estimate_topic">
    <choice value="imu"/>
    <choice value="quaternion_stamped"/>
    <choice value="pose_stamped"/>
    <choice value="pose_with_covariance_stamped"/>
    <choice value="odometry"/>
  </arg>

  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <set_parameter name="use_sim_time" value="$(var use_sim_time)"/>
    <node pkg="quat_ref_node" exec="virtual_gyro" name="virtual_gyro" output="screen">
      <param from="$(var params_file)"/>
      <param name="clock_mode" value="$(var clock_mode)"/>
      <param name="rate_multiplier" value="$(var rate_multiplier)"/>
    </node>
    <node if="$(var truth_monitor)" pkg="quat_ref_node" exec="truth_monitor" name="truth_monitor"
          output="screen">
      <param name="estimate_topic" value="$(var estimate_topic)"/>
      <param name="estimate_type" value="$(var estimate_type)"/>
    </node>
  </group>
</launch>
