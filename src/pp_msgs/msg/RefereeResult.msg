# The simulated referee's verdict on one ball, published once the ball is dead.
#
# pp_msgs message contract v2 (docs/MESSAGES.md: every field, the migration from v1).
# A field that may be unset has a *_valid flag beside it; no NaN or zero value stands for
# "not given". Fields a flag declares unset are zero.
#
# header.stamp is the time of the verdict (simulated world clock).
# header.frame_id is the world frame of the points (normally `table`).
std_msgs/Header header

# The ball judged: the trajectory_id of its states, predictions and goals (see BallState).
uint32 trajectory_id

# Outcome of the ball. OUTCOME_UNKNOWN (0) is never sent: a default-constructed result
# names no outcome.
uint8 OUTCOME_UNKNOWN = 0
uint8 OUTCOME_RETURNED = 1
uint8 OUTCOME_MISSED = 2
uint8 OUTCOME_NET = 3
uint8 OUTCOME_OUT = 4
uint8 OUTCOME_NO_GOAL = 5
uint8 OUTCOME_SERVE_FAULT = 6
uint8 outcome
# Human-readable explanation of the outcome.
string detail

# The goal_id of the strike goal the world executed on this ball (see StrikeGoal), valid
# when goal_valid (false when no goal was executed).
bool goal_valid
uint32 goal_id

# True when the ball centre was within the paddle radius of the point where the goal expected
# it (racket centre + ball radius along the face normal) at the hit time.
bool hit
# Distance between the ball centre and that expected point at the hit time [m], valid when
# hit_distance_valid (false without an executed goal, or when its hit time lay outside the
# flight).
bool hit_distance_valid
float64 hit_distance

# True when the returned ball cleared the net; true when it landed on the opponent's half.
bool cleared_net
bool landed_on_opponent_half

# Landing point of the returned ball on the table plane [m], valid when landing_valid.
bool landing_valid
geometry_msgs/Point landing_point

# Target the executed strike goal asked for [m], valid when target_valid (false without an
# executed goal), and the distance of the landing from it [m], valid when landing_valid and
# target_valid.
bool target_valid
geometry_msgs/Point target_point
float64 landing_error
