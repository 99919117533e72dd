<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>srl_common</name>
  <version>0.1.0</version>
  <description>Code shared by the SRL control packages: QoS profiles, declared-parameter helpers, message/numpy conversion, rosbags typestore loading for srl_interfaces, diagnostics with once-per-cause reporting, the node entry point and the process test harness.</description>
  <maintainer email="srl-control@users.noreply.github.com">SRL control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>srl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- srl_common.testing is the workspace's pytest plugin -->
  <exec_depend>python3-pytest</exec_depend>
  <!-- srl_common.fuzzing and fuzz_messages: the fuzz suites' hypothesis strategies -->
  <exec_depend>python3-hypothesis</exec_depend>
  <test_depend>rosgraph_msgs</test_depend>
  <!-- No rosdep key, pip (README): mcap (recovering a killed recording); tests: mcap-ros2-support.
       The Panda URDF is shipped in robots/ (example-robot-data is in no rosdistro). -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
