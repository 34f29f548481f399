<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ppf_tma</name>
  <version>0.1.0</version>
  <description>
    Robust bearings-only target motion analysis with the possibility particle filter
    (Ristic, Houssineau, Arulampalam): filter core, tracker and simulator nodes, bag tools.
  </description>
  <maintainer email="dev@ppf-tma.invalid">ppf_tma developers</maintainer>
  <license file="LICENSE">Apache-2.0</license>

  <!-- Keys: ppf_tma/dependencies.py (the one home; test/test_dependencies.py checks this
       list against the code's imports). Keys not in rosdistro yet are defined in
       rosdep/ppf_tma.yaml: add it to rosdep's sources (docs/ros.md, Packaging). -->

  <!-- ROS packages -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ppf_tma_msgs</exec_depend>

  <!-- Python packages (keys of rosdistro's rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-pymap3d</exec_depend>
  <!-- Python packages without a rosdistro key yet (defined in rosdep/ppf_tma.yaml) -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-stonesoup-pip</test_depend>
  <test_depend>mcap-ros2-support</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
