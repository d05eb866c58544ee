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
    # the session racket: nominal (the one the planners assume), worn (k_e -10 %, k_v +30 %,
    # a restitution that falls with the impact speed) or coefficients such as
    # "k_e=0.72 k_v=0.5 k_e_slope=-0.01"; each ball's racket is drawn around it
    racket: nominal
    # lockstep with the slowest camera: on a loaded machine the world waits for it
    max_camera_lag: 0.02
    publish_clock: true
    frame_id: table
