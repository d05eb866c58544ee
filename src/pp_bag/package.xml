<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pp_bag</name>
  <version>0.1.0</version>
  <description>The rosbag2 (MCAP) recorder and player nodes, the bag writer, recovery of a killed recording, replay with the original timing and the pp bag tools (info, export, compare, play, reindex).</description>
  <maintainer email="pp@example.org">pp team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>pp_common</exec_depend>
  <exec_depend>pp_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
