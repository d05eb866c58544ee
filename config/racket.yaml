# Parameters of the racket planner node (pp_racket.planner_node).
planner:
  ros__parameters:
    # the simulated world's /clock is the time of the predictions' stamps; on a robot whose
    # stamps are the system clock set this false
    use_sim_time: true
    planner: physics                  # physics, cascade or lwr; switchable at run time
    # paper 004's robot swings at one speed; the value is ours (read-only)
    speed_mode: fixed
    racket_speed: 1.5
    swing_direction: [1.0, 0.0, 0.0]
    max_racket_speed: 8.0
    # landing targets: fixed (default_target), alternate_corners, grid9 or grid6; the
    # racket/target topic overrides them
    target_pattern: fixed
    default_target: [2.1, 0.0, 0.0]
    # the robot's limits (pp_racket.workspace.Workspace), read-only, validated at start (an
    # inconsistent set stops the node naming the parameter); every STATUS_OK goal is
    # checked against them just before it is published (pp_racket.safety)
    workspace.x_range: [-0.2, 0.8]      # box of the ball centre at the hit and of the
    workspace.y_range: [-0.9, 0.9]      # racket centre, table frame, (min, max) [m]
    workspace.z_range: [0.0, 0.8]
    workspace.max_alpha_deg: 75.0       # face angles of paper 003, |alpha|, |beta| [deg]
    workspace.max_beta_deg: 75.0
    workspace.max_racket_speed: 8.0     # [m/s] (paper 000's arm); >= the planner's speed
    workspace.lead_time: 0.1            # the driver needs the goal this long before the hit [s]
    workspace.horizon: 2.0              # no goal for a hit further ahead [s]
    workspace.max_prediction_age: 0.25  # no goal from an older (or future) prediction [s]
    # re-planning as the predictions improve
    replan_period: 0.05
    replan_distance: 0.02
    lost_timeout: 0.25
    # the incoming spin at the strike: auto (the prediction's strike_spin when valid, else
    # the estimate from its predicted velocities), prediction, estimate or none
    spin_source: auto
    frame_id: table
    prediction_topic: ball/prediction
    target_topic: racket/target
    goal_topic: strike_goal
    pose_topic: racket/pose
    twist_topic: racket/twist
