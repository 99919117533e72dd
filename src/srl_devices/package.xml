<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>srl_devices</name>
  <version>0.1.0</version>
  <description>Real devices for the SRL graph: serial bridges (our versioned frame protocol) for the extra finger, the planar XRA, the ViPro board and the haptic display, with pty emulators; LSL inlets for eye trackers, respiration belts, EMG amplifiers and motion capture.</description>
  <maintainer email="srl-control@users.noreply.github.com">SRL control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>srl_common</exec_depend>
  <exec_depend>srl_interfaces</exec_depend>
  <exec_depend>sim_robots</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <!-- no rosdep key, pip (README): pylsl (LSL inlets; bundles liblsl) -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
