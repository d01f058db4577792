<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>lwr4_fri_bridge</name>
  <version>0.1.0</version>
  <description>ROS 2 driver for the KUKA LWR4+ over the Fast Research Interface 1.0 (KRC2lr),
    with a KRC simulator that speaks the real UDP protocol.</description>
  <maintainer email="maintainers@lwr4-fri-bridge.invalid">lwr4_fri_bridge maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- The compiled inverse kinematics kernel (lwr4_fri_bridge/kinematics/csrc) needs the
       Python headers and a C compiler (build-essential) at build time. -->
  <build_depend>python3-dev</build_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- ruckig (community edition) has no rosdep key: install it with `pip install ruckig`. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
