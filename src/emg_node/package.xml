<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>emg_node</name>
  <version>0.1.0</version>
  <description>High-density EMG decoder with multilayer non-negative matrix factorisation synergies (seed 001, chapter 6): streaming preprocessing, calibration and proportional 2-DoF velocity.</description>
  <maintainer email="srl-control@users.noreply.github.com">SRL control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>srl_common</exec_depend>
  <exec_depend>srl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>ament_index_python</test_depend>
  <test_depend>diagnostic_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
