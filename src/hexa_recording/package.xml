<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexa_recording</name>
  <version>0.1.0</version>
  <description>Recording and replay for hexa: the rosbag2-compatible MCAP writer, the topic recorder, CAN frame recording, bag recovery, run metadata and replay.</description>
  <maintainer email="hexa@example.com">hexa maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hexa_runtime</exec_depend>
  <exec_depend>hexa_kinematics</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- mcap (the MCAP writer and reader) has no rosdep key at all (no python3-mcap, no
       python3-mcap-pip in rosdistro's rosdep/python.yaml, checked 2026-12-15): install it with
       pip (requirements.txt's version), as docker/Dockerfile does. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
