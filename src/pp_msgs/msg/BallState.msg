# The 3D state of the ball at one instant, in the world frame.
#
# pp_msgs message contract v2 (docs/MESSAGES.md: every field, the migration from v1).
# A field that may be unset has a *_valid flag beside it (a covariance: all zeros); no NaN
# or zero value stands for "not given".
#
# header.stamp is the instant the state refers to (the exposure time of the fused frames).
# header.frame_id is the world frame, normally `table`: origin at the centre of the robot's
# end line on the playing surface, +x toward the opponent, +y to the robot's left, +z up.
std_msgs/Header header

# Identifier of the ball's flight, given by whoever makes the states (the fusion node's
# trajectory segmenter, or the simulated world for its truth): a new id when a new ball is
# served, increasing within a session. Every message about the same ball carries the same
# id (PredictedTrajectory, StrikeGoal, RefereeResult); ids of different sessions are
# unrelated.
uint32 trajectory_id

# Position of the ball centre [m].
geometry_msgs/Point position

# Velocity [m/s]; velocity_valid is false until enough samples exist to estimate it.
bool velocity_valid
geometry_msgs/Vector3 velocity

# Angular velocity [rad/s] in the world frame; spin_valid is false when the spin is not
# known (fused states: always).
bool spin_valid
geometry_msgs/Vector3 spin

# Position covariance [m^2], row-major 3x3 in the order (x, y, z); all zeros = unknown.
float64[9] position_covariance

# Frame ids of the cameras whose detections produced this state (empty for simulated truth).
string[] cameras

# RMS reprojection error of the triangulated point over the cameras used [px], valid when
# reprojection_error_valid (false for simulated truth).
bool reprojection_error_valid
float64 reprojection_error
