<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pp_predict</name>
  <version>0.1.0</version>
  <description>Ball trajectory prediction: physics (papers 000, 002, 003 and an EKF) and neural-network (paper 000 dual and single ANN, numpy inference) predictors, their offline evaluation and ANN training, and the predictor node that runs the one selected by parameter.</description>
  <maintainer email="pp@example.org">pp team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pp_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>pp_msgs</exec_depend>
  <exec_depend>pp_physics</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <!-- torch only trains the networks: `pp train` needs it, and so do the training tests
       (test/data/test_predict_ann.py). Nothing at run time does: inference is numpy, and the node
       and every predictor import and run without it (test/test_no_torch.py). -->
  <test_depend>python3-torch</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
