<?xml version="1.0"?>
<!--
  ppf_tma's managed tracker (tracker_managed, a lifecycle node named "tracker"): the tracker
  of tracker.launch.xml, brought up by lifecycle transitions. With autostart:=true (the
  default here) the node configures and activates itself, as nav2's nodes do without a
  lifecycle manager; with autostart:=false it waits, unconfigured, for
  ros2 lifecycle set /tracker configure (then activate).

    ros2 launch ppf_tma tracker_managed.launch.xml bearing_topic:=/sonar/bearing odom_topic:=/odom
    ppf-tma launch ppf_tma tracker_managed.launch.xml autostart:=false

  The arguments are tracker.launch.xml's (test/test_launch_files.py checks that every one of
  them is here with the same default), and autostart.
-->
<launch>
  <arg name="namespace" default=""
       description="Namespace of the tracker (e.g. /a: /a/track/estimate; its inputs follow)"/>
  <arg name="tracker_name" default="tracker" description="Node name of the tracker"/>
  <arg name="tracker_params_file" default="$(find-pkg-share ppf_tma)/config/tracker.yaml"
       description="ROS 2 params file of the tracker node"/>
  <arg name="filter" default="mle"
       description="Filter of every contact: ppf | pf | ekf | mpekf | rpekf | ukf | imm | mle"/>
  <arg name="particles" default="5000" description="Particles per contact (pf, ppf)"/>
  <arg name="world_frame" default=""
       description="Frame of the estimates; odometry in another frame is dropped (empty: the first odometry's frame)"/>
  <arg name="accept_any_odom_frame" default="false"
       description="Use odometry whatever its header.frame_id"/>
  <arg name="use_sim_time" default="false" description="Run the tracker on /clock"/>
  <arg name="log_level" default="info"
       description="Log level of the tracker: debug | info | warn | error | fatal"/>
  <arg name="respawn" default="false"
       description="Start the tracker again when its process exits (true | false)"/>
  <arg name="respawn_delay" default="1.0"
       description="Seconds between the tracker's exit and its respawn"/>
  <arg name="bearing_topic" default="bearing"
       description="Bearings to track (relative names are in the tracker's namespace)"/>
  <arg name="odom_topic" default="ownship/odom"
       description="Ownship odometry (relative names are in the tracker's namespace)"/>
  <arg name="fix_topic" default="ownship/fix"
       description="Ownship fixes, sensor_msgs/NavSatFix (relative names are in the tracker's namespace)"/>
  <arg name="autostart" default="true"
       description="Configure and activate the node at start (false: wait for lifecycle transitions)"/>

  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <node pkg="ppf_tma" exec="tracker_managed" name="$(var tracker_name)" output="screen"
          ros_args="--log-level $(var log_level)"
          respawn="$(var respawn)" respawn_delay="$(var respawn_delay)">
      <param from="$(var tracker_params_file)"/>
      <param name="filter" value="$(var filter)"/>
      <param name="particles" value="$(var particles)"/>
      <param name="world_frame" value="$(var world_frame)"/>
      <param name="accept_any_odom_frame" value="$(var accept_any_odom_frame)"/>
      <param name="use_sim_time" value="$(var use_sim_time)"/>
      <param name="autostart" value="$(var autostart)"/>
      <remap from="bearing" to="$(var bearing_topic)"/>
      <remap from="ownship/odom" to="$(var odom_topic)"/>
      <remap from="ownship/fix" to="$(var fix_topic)"/>
    </node>
  </group>
</launch>
