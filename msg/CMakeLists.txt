cmake_minimum_required(VERSION 3.8)
project(ductile_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(shape_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AppliedForce.msg"
  "msg/Attachment.msg"
  "msg/Collider.msg"
  "msg/ColliderContact.msg"
  "msg/ContactState.msg"
  "msg/DeformedMesh.msg"
  "msg/FractureEvent.msg"
  "msg/GripperState.msg"
  "srv/Attach.srv"
  "srv/Detach.srv"
  DEPENDENCIES builtin_interfaces geometry_msgs shape_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
