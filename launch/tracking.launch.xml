<?xml version="1.0"?>
<!--
  The simulator and the tracker together (sim.launch.xml and tracker.launch.xml): a simulated
  sonar and ownship, and the tracker on their topics.

    ros2 launch ppf_tma tracking.launch.xml filter:=rpekf time_scale:=100.0
    ppf-tma launch ppf_tma tracking.launch.xml filter:=rpekf time_scale:=100.0

  Every argument of the two included files is an argument of this one (launch configurations
  reach included files, as in any ROS 2 launch): filter, particles, tracker_params_file,
  noise, nu, time_scale, contacts, sim_params_file, ... (ros2 launch -s / ppf-tma launch -s
  lists them). namespace puts both nodes in one namespace.
-->
<launch>
  <arg name="namespace" default=""
       description="Namespace of the sim and the tracker (e.g. /a: /a/bearing, /a/track/estimate)"/>
  <arg name="use_sim_time" default="false"
       description="The sim publishes /clock and the tracker runs on it"/>
  <arg name="wait_for_subscribers" default="1"
       description="The sim waits for this many bearing subscribers (the tracker, ...)"/>

  <group>
    <include file="$(find-pkg-share ppf_tma)/launch/sim.launch.xml">
      <arg name="namespace" value="$(var namespace)"/>
      <arg name="publish_clock" value="$(var use_sim_time)"/>
      <arg name="wait_for_subscribers" value="$(var wait_for_subscribers)"/>
    </include>
  </group>
  <group>
    <include file="$(find-pkg-share ppf_tma)/launch/tracker.launch.xml">
      <arg name="namespace" value="$(var namespace)"/>
      <arg name="use_sim_time" value="$(var use_sim_time)"/>
    </include>
  </group>
</launch>
