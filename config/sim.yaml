# Parameters of the simulated world (pp_sim.sim_node).
sim:
  ros__parameters:
    seed: 1
    rate: 1.0
    truth_rate: 1000.0
    pause: 0.8
    first_serve: 2.0      # world time for DDS matching before the first ball
    bounces: 1
    presets: [topspin, backspin, nospin, sidespin]
    randomize: true
    # lockstep with the slowest camera: on a loaded machine the world waits for it
    max_camera_lag: 0.02
    publish_clock: true
    frame_id: table
