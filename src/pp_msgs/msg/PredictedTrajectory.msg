# A predicted future flight of the ball, in the world frame.
#
# pp_msgs message contract v2 (docs/MESSAGES.md: every field, the migration from v1).
# A field that may be unset has a *_valid flag beside it (a covariance: all zeros); no NaN
# or zero value stands for "not given". Fields a flag declares unset are zero.
#
# header.stamp is the stamp of the latest ball state used by the prediction.
# header.frame_id is the world frame of every point and vector (normally `table`).
std_msgs/Header header

# The trajectory_id of the BallStates the prediction was made from (see BallState): each
# new prediction of a ball replaces the earlier ones of the same id.
uint32 trajectory_id

# Name of the predictor that produced this prediction, e.g. `physics/ekf` or `dual_ann`.
string predictor

# Number of ball states the prediction used.
uint32 observations_used

# Sampled future flight, N samples: times since header.stamp [s] (N values), positions
# [m] and velocities [m/s] as flat arrays x0 y0 z0 x1 y1 z1 ... (3 N values each).
# velocities is empty when the predictor does not give them.
float64[] sample_times
float64[] positions
float64[] velocities

# Predicted bounce on the robot's half of the table: bounce_time and bounce_point are
# valid when bounce_valid.
bool bounce_valid
builtin_interfaces/Time bounce_time
geometry_msgs/Point bounce_point

# The predicted hit (after the bounce): the point hit_policy chooses on the sampled flight
# in the hit volume hit_box (pp_physics.hit; docs/MESSAGES.md), or under the policy
# `plane` the crossing of the strike plane x = strike_plane_x (paper 000's protocol).
# strike_time, strike_point [m] and strike_velocity [m/s] are valid when strike_valid.
bool strike_valid
float64 strike_plane_x
builtin_interfaces/Time strike_time
geometry_msgs/Point strike_point
geometry_msgs/Vector3 strike_velocity

# Covariance of strike_point [m^2], row-major 3x3 in the order (x, y, z); all zeros = unknown.
# Under `plane` the point's spread in the plane (x row and column zero); under the volume
# policies the ball centre's at strike_time.
float64[9] strike_point_covariance

# How the hit was chosen (since 0.3.0): hit_policy is one of plane, rising, apex, falling;
# hit_height [m] is the ball centre height above the playing surface of rising and
# falling; hit_box [m] is the volume (x_min, x_max, y_min, y_max, z_min, z_max), table
# frame, that the flight is sampled through (all zeros under `plane`, which ignores it).
string hit_policy
float64 hit_height
float64[6] hit_box

# The predictor's probability [0, 1] that the ball enters the hit volume after its bounce,
# valid when hit_probability_valid: 1 for a hit on the predicted flight; below 1 for a hit
# the flight's uncertainty makes possible (strike_valid), or for "no hit" (strike_valid
# false: below 1 - the predictor's no_hit_confidence).
bool hit_probability_valid
float64 hit_probability

# Spin of the ball at the strike [rad/s], world frame, valid when strike_spin_valid (only
# a predictor that estimates the spin gives it: `physics/ekf`), and its covariance
# [rad^2/s^2], row-major 3x3 in the order (x, y, z); all zeros = unknown.
bool strike_spin_valid
geometry_msgs/Vector3 strike_spin
float64[9] strike_spin_covariance

# Compute time of this message [s]: the predictor's time on the state that produced it
# (wall clock). The same field, name and type in every pp_msgs message that carries one.
float64 processing_time
