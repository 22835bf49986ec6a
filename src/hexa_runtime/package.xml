<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hexa_runtime</name>
  <version>0.1.0</version>
  <description>What every hexa process shares: real-time scheduling, the deadline loop, the host cycle and its participant protocols, GC policy, node main, DDS on loopback, YAML loading, parameter schemas, the JointState CDR codec, the drive names.</description>
  <maintainer email="hexa@example.com">hexa maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
