<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pp_bringup</name>
  <version>0.1.0</version>
  <description>Graph files to node processes (launch, its check, process groups, warm spares, the ros2 launch twin), the closed-loop demo, the graph harness, the relay node and the pp command line, which finds its commands in the pp.commands entry points.</description>
  <maintainer email="pp@example.org">pp team</maintainer>
  <license>Apache-2.0</license>


  <exec_depend>pp_common</exec_depend>
  <exec_depend>pp_msgs</exec_depend>
  <exec_depend>pp_physics</exec_depend>
  <exec_depend>pp_vision</exec_depend>
  <exec_depend>pp_predict</exec_depend>
  <exec_depend>pp_racket</exec_depend>
  <exec_depend>pp_sim</exec_depend>
  <exec_depend>pp_bag</exec_depend>
  <exec_depend>pp_viz</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
