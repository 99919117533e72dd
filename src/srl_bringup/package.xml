<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>srl_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the SRL control workspace: graph files, the demo, tools (play, record, calibrate, offline, evaluate) and evaluation.</description>
  <maintainer email="srl-control@users.noreply.github.com">SRL control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>srl_common</exec_depend>
  <exec_depend>srl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>sim_robots</exec_depend>
  <exec_depend>vibrotactile_node</exec_depend>
  <exec_depend>ikns_node</exec_depend>
  <exec_depend>gaze_breath_node</exec_depend>
  <exec_depend>emg_node</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- tests also import mcap-ros2-support, the neurokit2 breathing subject imports neurokit2
       (no rosdep keys: pip, see README) -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>srl_devices</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>sensor_msgs</test_depend>
  <test_depend>std_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
