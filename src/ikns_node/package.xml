<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ikns_node</name>
  <version>0.1.0</version>
  <description>Intrinsic Kinematic Null Space (IKNS) decoder of an arm doing a task, and the foot-based EKNS alternative (seed 000, section 4): calibration, natural-neighbour interpolation and the shared command.</description>
  <maintainer email="srl-control@users.noreply.github.com">SRL control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>srl_common</exec_depend>
  <exec_depend>srl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- tests also run srl_bringup's CLI; a test_depend on it would be a cycle (srl_bringup depends on this package) -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-filterpy-pip</test_depend>
  <test_depend>ament_index_python</test_depend>
  <test_depend>rosgraph_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
