# Parameters of the predictor node (pp_predict.predictor_node).
predictor:
  ros__parameters:
    predictor: physics/ekf
    # the hit: the first point rising through hit_height above the table, on the flight
    # through the hit volume (the planner's workspace box less 0.02 m); `plane` is paper
    # 000's strike plane x = strike_x (pp_physics.hit, docs/PREDICTORS_PHYSICS.md)
    hit_policy: rising
    hit_height: 0.2
    # a "no hit" only when the ball enters the volume with a chance under 1 - this
    no_hit_confidence: 0.95
    strike_x: 0.4
    observations: 10
    # the latest states a window predictor reads (a recursive filter, physics/ekf, takes
    # the whole flight, each state once)
    max_observations: 80
    # a state further than this in time from its flight's last one does not continue it [s]
    max_stamp_jump: 1.0
    # a state that waited longer than this in the node's queue joins its flight without a
    # prediction: a node that fell behind catches up on the newest states [s]; 0 (off)
    # predicts every state, as a replay faster than real time needs (0.03 on a robot, with
    # executor single: docs/BENCHMARKS.md, "The graph alone")
    max_queue_lag: 0.0
    # a flight whose last states move slower than this gets no prediction [m/s]
    min_flight_speed: 0.5
    # where a ball may be (table frame [m]) and how fast [m/s]: states outside are refused
    envelope:
      x_min: -6.0
      x_max: 9.0
      y_max: 4.5
      z_min: -1.0
      z_max: 6.0
      max_speed: 40.0
    state_topic: ball/state
    prediction_topic: ball/prediction
    # rclpy's EventsExecutor: less CPU per state (docs/LAUNCH.md, "The executor of a
    # node"); it passes no message info, so max_queue_lag must stay 0 with it
    executor: events
