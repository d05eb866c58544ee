# The simulated world's true ball states, several consecutive samples in one message.
#
# pp_msgs message contract v2 (docs/MESSAGES.md: every field, the migration from v1).
# The simulated cameras read the truth from these batches (one callback per batch instead
# of one per 1 kHz sample); the same samples also go out one per message as BallState on
# `ball/truth`, which bags, referee tools and tests read (and which carries the spin).
#
# header.stamp is the instant of the last sample of the batch; header.frame_id is the
# world frame of every position and velocity (normally `table`, as in BallState).
std_msgs/Header header

# N samples, in time order (non-decreasing): the world time of each [s], the same instant
# as the header.stamp of that sample's BallState on `ball/truth` (to the nanosecond).
float64[] sample_times

# The trajectory_id of each sample (see BallState): N values.
uint32[] trajectory_id

# Position of the ball centre [m] and velocity [m/s] of each sample, as flat arrays
# x0 y0 z0 x1 y1 z1 ... (3 N values each).
float64[] positions
float64[] velocities
