# Parameters of the vision stage: the fusion node and the detector core (used by the
# detector nodes of real cameras and by the simulated camera processes alike).
fusion:
  ros__parameters:
    rig: rigs/paper000.yaml
    rig_scale: 0.5        # the simulated cameras render 640x512 from the 1280x1024 rig
    method: lsq
    pixel_sigma: 0.3
    gate_px: 3.0
    min_cameras: 2
    sync_tolerance: 0.001
    # the simulated cameras share two cores with the world and may lag one another by
    # much more than real triggered cameras would
    max_delay: 1.0
    # a detection further than this from the rig clock (the median of the cameras' latest
    # stamps) is not fused: a far-future or far-past stamp; must exceed max_delay
    max_stamp_jump: 5.0
    # where a fused ball may be (table frame [m]) and how fast [m/s]: a point outside is not
    # published (pp_physics.envelope)
    envelope:
      x_min: -6.0
      x_max: 9.0
      y_max: 4.5
      z_min: -1.0
      z_max: 6.0
      max_speed: 40.0
    velocity_window: 7
    frame_id: table
    # rclpy's EventsExecutor: less CPU per detection (docs/LAUNCH.md, "The executor of
    # a node"); the fusion runs on its detections' stamps (use_sim_time false)
    executor: events
