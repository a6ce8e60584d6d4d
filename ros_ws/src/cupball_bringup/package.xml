<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cupball_bringup</name>
  <version>0.2.0</version>
  <description>Launcher of the cupball graph, clock driver, recorder, replay controller and pytest fixture.</description>
  <maintainer email="cupball@example.org">cupball developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>cupball_core</exec_depend>
  <exec_depend>cupball_ros</exec_depend>
  <exec_depend>cupball_plant</exec_depend>
  <exec_depend>cupball_sensor</exec_depend>
  <exec_depend>estimator</exec_depend>
  <exec_depend>ofc_controller</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-pytest</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
