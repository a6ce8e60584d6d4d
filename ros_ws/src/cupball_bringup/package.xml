<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cupball_bringup</name>
  <version>0.1.0</version>
  <description>Launch scripts, clock driver, recorder and batch simulator of the cupball graph.</description>
  <maintainer email="cupball@example.org">cupball developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>cupball_plant</exec_depend>
  <exec_depend>cupball_sensor</exec_depend>
  <exec_depend>estimator</exec_depend>
  <exec_depend>ofc_controller</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
