cmake_minimum_required(VERSION 3.8)
project(hexa_msgs_py)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/CanFrame.msg"
  "srv/SolveIK.srv"
  "srv/SolveFK.srv"
  "srv/CheckPayload.srv"
  "action/MoveToPose.action"
  "action/FollowPath.action"
  DEPENDENCIES geometry_msgs std_msgs nav_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
