# A racket command for a robot driver: the racket's pose and velocity at the hit.
#
# pp_msgs message contract v2 (docs/MESSAGES.md: every field, the migration from v1).
# A field that may be unset has a *_valid flag beside it (or, for the racket, the status);
# no NaN or zero value stands for "not given". Fields declared unset are zero.
#
# header.stamp is the stamp of the prediction the goal was planned from.
# header.frame_id is the world frame of every position and vector (normally `table`).
#
# Racket frame (right-handed), origin at the racket centre (the centre of the hitting
# face's surface):
#   x_r  the face normal, out of the hitting face toward the incoming ball;
#   y_r  in the face, horizontal (perpendicular to the world z axis), so the roll is fixed;
#   z_r  = x_r cross y_r, in the face, away from the handle: the handle points along -z_r.
# With the face angles (alpha, beta) of paper 003 the frame is R = Rz(alpha) Ry(beta), the
# columns of pp_physics.contacts.racket_frame(alpha, beta); the angles of an orientation are
# pp_physics.racket_pose.racket_angles_from_quaternion (one representation here, the
# quaternion; every other form is derived from it by that module).
# The ball touches the face at the racket centre, so the ball centre at the hit is
#   hit_point = racket_pose.position + r * x_r      (r = ball radius, 0.02 m).
#
# Re-planning: goal_id increases with every goal a planner node sends; a goal whose goal_id
# is not above the newest one seen for its trajectory_id is stale. For one trajectory_id:
#   STATUS_OK         replaces every earlier goal;
#   STATUS_CANCELLED  withdraws every earlier goal (the ball was lost or the prediction
#                     withdrawn): nothing is to be executed until a newer STATUS_OK goal;
#   any other status  (a re-plan rejected, with no solution or too late) is published for
#                     information and replaces nothing: the driver keeps the last
#                     STATUS_OK goal, to execute at its hit time, until a newer STATUS_OK
#                     goal or a cancel comes. From the held goal's deadline on the driver
#                     is committed to it: a cancel then comes too late.
# A goal whose status is not STATUS_OK is never itself executed; `reason` says why.
std_msgs/Header header

# The ball the goal is for: the trajectory_id of the prediction it was planned from (see
# BallState).
uint32 trajectory_id
uint32 goal_id

# Name of the planner, e.g. `cascade`, `physics`, `lwr`.
string planner

# Status of the goal. STATUS_UNSET (0) is never sent and never executed: a
# default-constructed goal is no order.
uint8 STATUS_UNSET = 0
uint8 STATUS_OK = 1
uint8 STATUS_REJECTED_WORKSPACE = 2
uint8 STATUS_REJECTED_LIMITS = 3
uint8 STATUS_NO_SOLUTION = 4
uint8 STATUS_TOO_LATE = 5
uint8 STATUS_CANCELLED = 6
uint8 status
# Human-readable reason when status is not STATUS_OK (which limit, by how much); empty
# otherwise.
string reason

# The strike the goal was planned for, valid when strike_valid (always for STATUS_OK; a
# STATUS_CANCELLED goal of a ball never planned has none): the time of the hit, the time by
# which the driver must have this goal to make it, the ball centre at the hit [m], the ball
# velocity just before it [m/s] (predicted), and where the return should land on the
# opponent's half [m] (table surface, z = 0).
bool strike_valid
builtin_interfaces/Time hit_time
builtin_interfaces/Time deadline
geometry_msgs/Point hit_point
geometry_msgs/Vector3 ball_velocity
geometry_msgs/Point target_point

# Racket at the hit, given only for STATUS_OK (otherwise the identity pose at the origin
# and zero velocities): position of the racket centre [m] and orientation of the racket
# frame; velocity of the racket centre [m/s] and the racket's angular velocity [rad/s]
# (all zeros: the planner asks for none).
geometry_msgs/Pose racket_pose
geometry_msgs/Vector3 racket_velocity
geometry_msgs/Vector3 racket_angular_velocity

# Where the planner expects the return to land [m] (table surface), valid when
# predicted_landing_valid (false when the planner gives none, and for every status but
# STATUS_OK).
bool predicted_landing_valid
geometry_msgs/Point predicted_landing_point

# Authentication (pp_msgs 0.5.0; docs/MESSAGES.md, docs/NETWORK.md "Who may command the
# robot"). A planner given a key signs every goal it publishes; a driver-side guard
# (pp_racket.guard_node) forwards only goals that verify, are fresh and are newer than the
# last it accepted. Unsigned (no key configured): auth_counter 0, key_id empty, signature
# empty.
#   auth_counter  starts at the signer's wall clock in microseconds when it starts and
#                 increases by one with every goal it signs, so that it never repeats across
#                 planner restarts while the key lives; a verifier accepts only a counter
#                 above the last one it accepted for that key_id;
#   key_id        the name of the key that signed (so that keys can be rotated);
#   signature     HMAC-SHA256 (32 bytes) over every other field of the goal, in the
#                 canonical encoding of pp_racket.goal_auth.goal_digest_input.
uint64 auth_counter
string key_id
uint8[] signature
