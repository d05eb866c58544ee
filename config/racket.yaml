# Parameters of the racket planner node (pp_racket.planner_node).
planner:
  ros__parameters:
    # the simulated world's /clock is the time of the predictions' stamps; on a robot whose
    # stamps are the system clock set this false
    use_sim_time: true
    planner: physics                  # physics, cascade, cascade_paper, cascade_spin or lwr; switchable at run time
    # free: the planner chooses the racket speed (<= max_racket_speed) and the flight time
    # (physics in free mode is the best row of `pp bench racket`, docs/BENCHMARKS.md);
    # fixed: paper 004's robot swings at racket_speed (the value is ours) (read-only)
    speed_mode: free
    racket_speed: 1.5
    swing_direction: [1.0, 0.0, 0.0]
    max_racket_speed: 8.0
    # the return limits (read-only; docs/RACKET.md, "Return limits"): a drive, not a lob.
    # Ball centre at most this high above the table surface [m] (no paper gives a drive's
    # apex: a drive crosses the net 0.05-0.30 m over its top and peaks just past it, about
    # 0.3-0.5 m above the table; a lob climbs 1-3 m)
    return.max_apex_height: 0.5
    return.min_net_clearance: 0.02    # the return's underside over the net top [m]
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
    # where to hit on the predicted flight through the workspace box: rising (through
    # hit_height above the table), apex, falling, plane (x = strike_x) or prediction (the
    # hit the prediction carries); never earlier than the lead time allows
    hit_policy: rising
    hit_height: 0.2
    strike_x: 0.4
    # racket identification (docs/RACKET.md, "Racket identification"): the racket contact
    # identified from the return flights and planned with; switchable at run time
    identification.enabled: true
    identification.file: ""               # e.g. ~/.pp/racket.json: kept across restarts
    identification.state_topic: ball/state
    identification.topic: diagnostics
    frame_id: table
    prediction_topic: ball/prediction
    target_topic: racket/target
    goal_topic: strike_goal
    pose_topic: racket/pose
    twist_topic: racket/twist
    # authenticated goals (docs/NETWORK.md, "Who may command the robot"; read-only): the
    # key file every goal is signed with (`pp auth keygen --out FILE`, mode 0600; never a
    # file of the repository or of a graph file's folder, e.g. ~/.pp/goal.key) and the
    # key's id in the goals ('': its default, the first 8 hex digits of its SHA-256).
    # "": goals unsigned, as the simulated demo runs (the node warns once at start)
    auth.key_file: ""
    auth.key_id: ""
