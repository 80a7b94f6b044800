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

  <!-- ROS 2 client library and interfaces -->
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

  <!-- Python libraries (rosdep keys) -->
  <!-- python3-numpy: standard rosdep key (Debian/Ubuntu python3-numpy) -->
  <exec_depend>python3-numpy</exec_depend>
  <!-- python3-numba: Debian/Ubuntu ship python3-numba; the rosdep key may not be
       in the rosdistro database yet. Otherwise: pip install numba -->
  <exec_depend>python3-numba</exec_depend>
  <!-- python3-yaml: standard rosdep key (PyYAML) -->
  <exec_depend>python3-yaml</exec_depend>
  <!-- python3-matplotlib: standard rosdep key -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- mcap has no distro package; rosdep "-pip" keys install from PyPI
       (pip install mcap). The key may not exist in rosdistro yet. -->
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
