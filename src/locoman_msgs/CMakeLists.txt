cmake_minimum_required(VERSION 3.16)
project(locoman_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/LatchCommand.msg"
  "msg/ContactState.msg"
  "msg/PlanStep.msg"
  "msg/Plan.msg"
  "msg/Violation.msg"
  "msg/WrenchProfile.msg"
  "msg/Support.msg"
  "msg/SceneObject.msg"
  "msg/Latch.msg"
  "msg/GraphNode.msg"
  "msg/GraphEdge.msg"
  "msg/LocomotionGraph.msg"
  "msg/ParkedModule.msg"
  "msg/WorldState.msg"
  "srv/PlanPath.srv"
  "srv/ValidatePlan.srv"
  "srv/GetScene.srv"
  "srv/SetWorldState.srv"
  "srv/CommandLatch.srv"
  "action/PlanTask.action"
  "action/ExecutePlan.action"
  DEPENDENCIES builtin_interfaces geometry_msgs sensor_msgs trajectory_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
