<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexa_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the hexa suite: all-in-one runner, demo scenario, launch files.</description>
  <maintainer email="hexa@example.com">hexa maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hexa_runtime</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>hexa_kinematics</exec_depend>
  <exec_depend>hexa_controller</exec_depend>
  <exec_depend>hexa_hil_bridge</exec_depend>
  <exec_depend>hexa_recording</exec_depend>
  <exec_depend>hexa_msgs_py</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- and mcap (demo, regress read the bags), from pip: rosdistro has no key for it (see
       hexa_hil_bridge's package.xml) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
