<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pp_racket</name>
  <version>0.1.0</version>
  <description>The racket planner: cascade network (paper 004), locally weighted regression (its baseline) and physics (paper 003) planners turning a predicted strike and a landing target into the racket's pose and velocity, and the planner node that publishes them as strike goals (with the standard PoseStamped/TwistStamped pair).</description>
  <maintainer email="pp@example.org">pp team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pp_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>pp_msgs</exec_depend>
  <exec_depend>pp_physics</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <!-- torch only trains the cascade network (`pp train cascade`); the planners and the
       node run on numpy. -->
  <test_depend>python3-torch</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
