<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexa_controller</name>
  <version>0.1.0</version>
  <description>Trajectory/setpoint controller of the hexa 6-DOF parallel mechanism.</description>
  <maintainer email="hexa@example.com">hexa maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hexa_runtime</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>hexa_kinematics</exec_depend>
  <exec_depend>hexa_msgs_py</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>ament_index_python</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-can</test_depend>
  <test_depend>hexa_hil_bridge</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
