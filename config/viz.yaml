# Parameters of the visualization node (pp_viz.viz_node, docs/VISUALIZATION.md).
viz:
  ros__parameters:
    # the simulated world's /clock stamps the states; on a robot set this false
    use_sim_time: true
    rate: 30.0              # most MarkerArray messages per second
    frame_id: table
