<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cupball_core</name>
  <version>0.2.0</version>
  <description>ROS-free core of cupball: configuration and its one YAML, model (paper eq. 7), scenario, noise, topic names, recording format, kalman_lqg solver and gain cache, component registry.</description>
  <maintainer email="cupball@example.org">cupball developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
