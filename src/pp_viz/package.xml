<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pp_viz</name>
  <version>0.1.0</version>
  <description>The visualization node: ball states, predictions, strike goals and the table as a visualization_msgs/MarkerArray for RViz and Foxglove (pp_viz.markers, no rclpy, and the node), and pp viz serve: the live graph to Foxglove over foxglove-sdk's WebSocket server.</description>
  <maintainer email="pp@example.org">pp team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>pp_common</exec_depend>
  <exec_depend>pp_physics</exec_depend>
  <exec_depend>pp_msgs</exec_depend>
  <exec_depend>pp_bag</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
