<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexa_hil_bridge</name>
  <version>0.1.0</version>
  <description>Hardware-in-the-loop bridge (CAN) of the hexa 6-DOF parallel mechanism.</description>
  <maintainer email="hexa@example.com">hexa maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hexa_runtime</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>hexa_kinematics</exec_depend>
  <exec_depend>hexa_recording</exec_depend>
  <exec_depend>hexa_msgs_py</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- cantools is no Debian/Ubuntu package: rosdistro's rosdep/python.yaml has no
       python3-cantools key, only python3-cantools-pip (pip: cantools). -->
  <exec_depend>python3-cantools-pip</exec_depend>
  <!-- mcap (the MCAP writer and reader of the recordings) is needed too, but rosdistro has no
       key for it at all (no python3-mcap, no python3-mcap-pip in rosdep/python.yaml, checked
       2026-12-15): install it with pip (requirements.txt's version), as docker/Dockerfile does. -->

  <test_depend>ament_index_python</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
