# tf2_msgs/msg/TFMessage only, as geometry2 (Jazzy) defines it: the message of /tf and
# /tf_static. No wheel ships tf2_msgs; the same definition gives the same type (and hash),
# so RViz and Foxglove read what the executor publishes.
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
