<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gear_dyn_ros</name>
  <version>0.1.0</version>
  <description>
    Real-time simulation of the nonlinear coupled bending-torsional dynamics of a spiral bevel
    gear pair on thrust bearings (time-varying mesh stiffness, static transmission error, gear
    backlash, bearing clearances) as a ROS 2 node streaming standard messages, with MCAP
    recording/replay and Poincare, spectrum and bifurcation analysis.
  </description>
  <maintainer email="gear-dyn-ros@example.com">gear_dyn_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS 2 client library and interfaces (ROS packages of jazzy/distribution.yaml) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- the message type descriptions the zero-padding encoder walks -->
  <exec_depend>rosidl_parser</exec_depend>
  <!-- /tf_static (the sensors' frames) goes to DDS only where tf2_msgs is installed -->
  <exec_depend>tf2_msgs</exec_depend>
  <!-- launch/gear_dyn.launch.xml (ros2 launch) -->
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <!-- Python libraries: only keys that exist in rosdep/python.yaml of ros/rosdistro
       (checked against its master of 2026-08-22, 8468e88).  The libraries without a key
       (mcap itself, zstandard, lz4, foxglove-sdk, dask, distributed) are the pip step of
       README.md "On a machine with ROS 2 Jazzy installed": requirements-ros.txt. -->
  <exec_depend>python3-numpy</exec_depend>
  <!-- python3-numba: debian and ubuntu entries only -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- mcap-ros2-support: a pip key (no distribution package); it pulls in the mcap
       library, which has no key of its own (requirements-ros.txt pins its version) -->
  <exec_depend>mcap-ros2-support</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-websockets</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
