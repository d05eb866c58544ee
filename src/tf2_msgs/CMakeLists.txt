# tf2_msgs/msg/TFMessage, built from its interface definition (ros2/geometry2, Jazzy) because
# no PyPI wheel carries tf2_msgs. Only the message the transform tree needs: the package's
# error message, service and action are left out; the message's RIHS01 type hash depends
# only on its own definition and those of its fields, and is checked against the official
# Jazzy one (test/unit/test_tf2_msgs.py).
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
