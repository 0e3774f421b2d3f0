cmake_minimum_required(VERSION 3.8)
project(nav_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "action/AutoCharging.action"
  "srv/DeleteMap.srv"
  "srv/GetMapInfo.srv"
  "srv/GetMapList.srv"
  "srv/GetString.srv"
  "srv/LoadMap.srv"
  "srv/SetMapName.srv"
  "srv/SetPose.srv"
  DEPENDENCIES action_msgs geometry_msgs nav_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
