<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pp_bench</name>
  <version>0.1.0</version>
  <description>Benchmarks and evaluation (pp bench, pp eval-predict), the load run, the fuzz and fault tooling, the bad-command-line cases and the layer-rule checker; not needed on a robot.</description>
  <maintainer email="pp@example.org">pp team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>pp_common</exec_depend>
  <exec_depend>pp_physics</exec_depend>
  <exec_depend>pp_msgs</exec_depend>
  <exec_depend>pp_vision</exec_depend>
  <exec_depend>pp_predict</exec_depend>
  <exec_depend>pp_racket</exec_depend>
  <exec_depend>pp_sim</exec_depend>
  <exec_depend>pp_bag</exec_depend>
  <exec_depend>pp_viz</exec_depend>
  <exec_depend>pp_bringup</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rosidl_parser</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
