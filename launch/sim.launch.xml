<?xml version="1.0"?>
<!--
  ppf_tma's simulator alone: ownship odometry on ownship/odom, bearings on bearing, the
  contacts' true states on target/truth (a stand-in for a sonar driver).

    ros2 launch ppf_tma sim.launch.xml time_scale:=100.0          (a ROS 2 install)
    ppf-tma launch ppf_tma sim.launch.xml time_scale:=100.0       (this venv, no ros2 launch)

  The node reads sim_params_file first; each argument below then sets its parameter, so an
  argument wins over the file (defaults equal the shipped file's). Every other parameter
  comes from the file: copy config/sim.yaml and pass sim_params_file:=/path/to/copy.yaml.
-->
<launch>
  <arg name="namespace" default=""
       description="Namespace of the sim's topics (e.g. /a: /a/bearing, /a/ownship/odom)"/>
  <arg name="sim_name" default="sim" description="Node name of the sim"/>
  <arg name="sim_params_file" default="$(find-pkg-share ppf_tma)/config/sim.yaml"
       description="ROS 2 params file of the sim node"/>
  <arg name="noise" default="gaussian"
       description="Bearing noise: gaussian | student-t | contaminated"/>
  <arg name="nu" default="3.0" description="Student-t degrees of freedom (noise:=student-t)"/>
  <arg name="outlier_fraction" default="0.05"
       description="Share of spurious bearings, uniform on the circle (noise:=contaminated)"/>
  <arg name="detection_probability" default="1.0"
       description="Probability that a scan has a bearing"/>
  <arg name="time_scale" default="1.0" description="Scenario seconds per wall second"/>
  <arg name="seed" default="0" description="Seed of every random number of the sim"/>
  <arg name="contacts" default="[target]"
       description="Contacts, a YAML list of 'id' or 'id:preset' (quote it in a shell)"/>
  <arg name="wait_for_subscribers" default="0"
       description="Wait until bearing has this many subscribers before the first message"/>
  <arg name="publish_clock" default="false"
       description="Publish /clock with the scenario's stamps (for use_sim_time nodes)"/>
  <arg name="ownship_mode" default="preset"
       description="Ownship path: preset | advised (from advise_at_s the leg the tracker's ~/advise_leg ranks best)"/>
  <arg name="advise_at_s" default="600.0"
       description="Scenario time of the leg advice, s (ownship_mode:=advised)"/>

  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <node pkg="ppf_tma" exec="sim" name="$(var sim_name)" output="screen">
      <param from="$(var sim_params_file)"/>
      <param name="noise" value="$(var noise)"/>
      <param name="nu" value="$(var nu)"/>
      <param name="outlier_fraction" value="$(var outlier_fraction)"/>
      <param name="detection_probability" value="$(var detection_probability)"/>
      <param name="time_scale" value="$(var time_scale)"/>
      <param name="seed" value="$(var seed)"/>
      <param name="contacts" value="$(var contacts)"/>
      <param name="wait_for_subscribers" value="$(var wait_for_subscribers)"/>
      <param name="publish_clock" value="$(var publish_clock)"/>
      <param name="ownship_mode" value="$(var ownship_mode)"/>
      <param name="advise_at_s" value="$(var advise_at_s)"/>
    </node>
  </group>
</launch>
