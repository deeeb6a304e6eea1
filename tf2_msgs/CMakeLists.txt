# tf2_msgs/msg/TFMessage (the message of /tf and /tf_static), for environments without
# ROS 2's tf2_msgs (it is not among the ros-jazzy-* wheels on PyPI). Same package, name and
# definition as geometry2's, hence the same type hash: RViz and tf2 on a system ROS 2
# read what our nodes publish. Built only where no tf2_msgs is found (tools/bootstrap.sh).
cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
