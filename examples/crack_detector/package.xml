<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>crack_detector</name>
  <version>0.1.0</version>
  <description>
    Example condition monitor for gear_dyn_ros: tracks the mesh-order sidebands of a DAQ
    channel and raises a /diagnostics WARN when they pass a threshold.
  </description>
  <maintainer email="gear-dyn-ros@example.com">gear_dyn_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>gear_dyn_ros</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
