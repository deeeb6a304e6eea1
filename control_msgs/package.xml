<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>control_msgs</name>
  <version>5.10.0</version>
  <description>
    The FollowJointTrajectory action and the JointTolerance and JointComponentTolerance
    messages it uses, as defined by ROS 2 Jazzy's ros-controls/control_msgs 5.x (same
    definitions, hence the same type hashes). fourpin builds it only where the real
    control_msgs is absent (the ros-jazzy-* wheels on PyPI have none); the other messages,
    services and actions of the original are not included.
  </description>
  <maintainer email="fourpin@example.com">fourpin developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>action_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>trajectory_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
