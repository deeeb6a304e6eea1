<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fourpin_sim</name>
  <version>0.1.0</version>
  <description>PyBullet simulation of the grasping cell: UR5e arm, four-pin gripper, camera and objects (sim_node).</description>
  <maintainer email="fourpin@example.com">fourpin developers</maintainer>
  <license>Apache-2.0</license>

  <!--
    The nodes are thin wrappers around the core library `fourpin` (repository root,
    src/fourpin), a plain Python package with its own PyPI dependencies (numpy, scipy,
    shapely, pybullet, torch, ...). It has no rosdep key: install it into the Python
    that runs ROS with `pip install -e .` at the repository root (bootstrap does this
    for the embedded environment).
  -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>fourpin_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <!-- FollowJointTrajectory (the workspace's control_msgs where ROS 2 has none) -->
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <!-- the shared rclpy helpers (conversions, the node main) -->
  <exec_depend>fourpin_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
