<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fourpin_ros</name>
  <version>0.1.0</version>
  <description>rclpy helpers shared by the fourpin nodes: message conversions, the in-hand camera input (camera_info + tf_static, rectified to the canonical view), the node main loop, node processes and a spinning client graph.</description>
  <maintainer email="fourpin@example.com">fourpin developers</maintainer>
  <license>Apache-2.0</license>

  <!-- the core library `fourpin` (repository root) is a plain Python package: see
       fourpin_sim/package.xml -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>fourpin_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
