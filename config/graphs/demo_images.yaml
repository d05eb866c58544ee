# The demo graph on the image path (`./pp demo --images`): the simulated cameras publish
# every frame as sensor_msgs/Image on <camera>/image_raw (bayer_rggb8, 640x512, stamped
# with the exposure time and the camera's optical frame id), as industrial camera drivers
# do, and one pp_vision detector node per camera detects the ball on them and publishes
# ball/detections, the topic the fusion node listens to; the rest is the demo graph.
# The detector nodes read the detector settings of the in-camera path from the same file
# (sim_cameras.yaml: its `/**` section, detector.* for 640x512), so both paths detect alike.
rig: rigs/paper000.yaml
nodes:
  - name: sim
    module: pp_sim.sim_node
    group: sim
    params_files: [sim.yaml]
  - name: '{camera}'
    for_each_camera: true
    module: pp_sim.camera_node
    group: sim
    params_files: [sim_cameras.yaml]
    parameters: {camera: '{camera}', seed: '{number}', output: images,
                 image_encoding: bayer_rggb8}
  - name: '{camera}_detector'
    for_each_camera: true
    module: pp_vision.detector_node
    params_files: [sim_cameras.yaml]
    # reliable, keep last 20 (image_depth), as the cameras publish (docs/CAMERAS.md)
    parameters: {image_topic: '{camera}/image_raw', image_reliable: true}
  - name: rig
    module: pp_vision.rig_node
    # /tf_static (table, the cameras' optical frames, robot_base); the simulated cameras
    # publish their own CameraInfo (docs/ROS_INTERFACES.md)
    params_files: [rig.yaml]
    parameters: {camera_info: false}
  - name: fusion
    module: pp_vision.fusion_node
    params_files: [vision.yaml]
  - name: predictor
    module: pp_predict.predictor_node
    params_files: [predict.yaml]
  - name: planner
    module: pp_racket.planner_node
    params_files: [racket.yaml]
  - name: viz
    module: pp_viz.viz_node
    # markers for RViz / Foxglove on viz/markers (docs/VISUALIZATION.md)
    params_files: [viz.yaml]
