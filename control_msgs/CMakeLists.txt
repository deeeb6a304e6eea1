# control_msgs/action/FollowJointTrajectory (the action of ros2_controllers'
# joint_trajectory_controller) and the two messages it uses, for environments without
# ROS 2's control_msgs (it is not among the ros-jazzy-* wheels on PyPI). Same package,
# names and definitions as ros-controls/control_msgs 5.x (Jazzy), hence the same type
# hashes: a controller or MoveIt on a system ROS 2 Jazzy talks to what our nodes send.
# Built only where no control_msgs is found (tools/bootstrap.sh).
cmake_minimum_required(VERSION 3.16)
project(control_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/JointComponentTolerance.msg"
  "msg/JointTolerance.msg"
  "action/FollowJointTrajectory.action"
  DEPENDENCIES action_msgs builtin_interfaces std_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
