# The demo graph: the simulated world seen by the cameras of the rig (paper 000's: two
# main cameras and an auxiliary one, each a process rendering its frames and running the
# ball detector core), the fusion node triangulating them into ball states, the predictor
# node, and the racket planner whose strike goals the simulated world executes.
# `pp launch config/graphs/demo.yaml` runs it (docs/LAUNCH.md); `--no-sim` drops the
# simulated world (group sim) to run the rest beside real camera drivers.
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
    parameters: {camera: '{camera}', seed: '{number}'}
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
