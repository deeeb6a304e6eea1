cmake_minimum_required(VERSION 3.16)
project(fourpin_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GripperCommand.msg"
  "msg/Grasp.msg"
  "msg/GraspResult.msg"
  "srv/EvaluateGrasp.srv"
  "srv/PlanGrasp.srv"
  "srv/SpawnObject.srv"
  "srv/Disturb.srv"
  "srv/ExecuteGrasp.srv"
  "srv/GraspState.srv"
  "action/ExecuteGrasp.action"
  DEPENDENCIES action_msgs geometry_msgs sensor_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
