# Parameters of the rig node (pp_vision.rig_node, docs/ROS_INTERFACES.md "The rig in ROS's
# interfaces"): the rig's transforms on /tf_static and each camera's CameraInfo, latched.
rig:
  ros__parameters:
    rig: rigs/paper000.yaml
    # each camera's sensor_msgs/CameraInfo on <camera>/camera_info from the rig file; false
    # where the camera drivers publish their own (the simulated cameras do: the demo graphs)
    camera_info: true
    camera_info_topic: '{camera}/camera_info'
    # the robot base in the table frame, x y z [m] qx qy qz qw: the demo's assumed arm base
    # 0.3 m behind the middle of the robot's end line, at the height of the playing
    # surface (not a measured robot: set your robot's, or '' for none)
    base.frame_id: robot_base
    base.pose: [-0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    # a world frame above the table ('' = the table frame is the root of the tree)
    world.frame_id: ''
    world.pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    republish_period: 0.0
