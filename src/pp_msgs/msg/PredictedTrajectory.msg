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

# Predicted crossing of the strike plane x = strike_plane_x (after the bounce):
# strike_time, strike_point [m] and strike_velocity [m/s] are valid when strike_valid.
bool strike_valid
float64 strike_plane_x
builtin_interfaces/Time strike_time
geometry_msgs/Point strike_point
geometry_msgs/Vector3 strike_velocity

# Covariance of strike_point [m^2], row-major 3x3 in the order (x, y, z); all zeros = unknown.
float64[9] strike_point_covariance

# Spin of the ball at the strike [rad/s], world frame, valid when strike_spin_valid (only
# a predictor that estimates the spin gives it: `physics/ekf`), and its covariance
# [rad^2/s^2], row-major 3x3 in the order (x, y, z); all zeros = unknown.
bool strike_spin_valid
geometry_msgs/Vector3 strike_spin
float64[9] strike_spin_covariance

# Compute time of this message [s]: the predictor's time on the state that produced it
# (wall clock). The same field, name and type in every pp_msgs message that carries one.
float64 processing_time
