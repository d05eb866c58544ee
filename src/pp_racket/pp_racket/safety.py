"""The last gate before a strike goal is published (no rclpy): :func:`gate`.

The planner node builds a goal message from a plan; before it goes out, :func:`gate`
checks the message itself, the numbers a driver would execute, against the configured
limits (pp_racket.workspace.Workspace, the one home of every limit check):

- the goal's stamp (that of the prediction it was planned from) lies within
  ``max_prediction_age`` of the clock: else ``stale``, and the goal is not published;
- every number of the pose, the velocities and the hit point is finite, the frame is the
  node's, the orientation a unit quaternion;
- the racket centre (``racket_pose.position``) and the ball centre (``hit_point``) lie in
  the workspace box, and the hit point is where the pose puts the ball (centre + r n);
- the face angles of the orientation and the racket speed lie within their limits;
- the goal's deadline is no later than hit time - lead time, the clock is not past it,
  and the hit is at most ``horizon`` ahead.

A goal whose status is not STATUS_OK is never executed (pp_msgs/StrikeGoal), so only an
OK goal is gated; any other passes as it is, with its own status. The node publishes an OK
goal only when the gate accepts it; a refused one goes out with the gate's status and
reason instead (for information: it replaces no earlier STATUS_OK goal of the ball), a
stale one not at all.
"""

import math
from typing import Tuple

import numpy as np

from pp_common.stamps import from_time
from pp_msgs.msg import StrikeGoal
from pp_physics.racket_pose import racket_angles_from_quaternion, racket_normal_from_quaternion
from pp_racket.adapters import STATUS_NAMES
from pp_racket.workspace import STATUS_OK, STATUS_REJECTED_LIMITS, STATUS_TOO_LATE, Workspace

#: [-] how far from 1 the orientation quaternion's norm may be
QUATERNION_TOLERANCE = 1e-6
#: [m] how far the goal's hit point may lie from the ball centre its pose implies
HIT_POINT_TOLERANCE = 1e-6
#: [ns] slack of the deadline against hit time - lead time: a double holds a wall-clock
#: time [s] to 0.24 us, so goals built from float seconds carry that much rounding
TIME_TOLERANCE_NS = 1000
_NS = 1_000_000_000


def _vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def gate(goal: StrikeGoal, workspace: Workspace, now: float, frame_id: str = 'table',
         ball_radius: float = 0.02) -> Tuple[str, str]:
    """(STATUS_OK, '') when the STATUS_OK goal `goal` may be published at `now` [s] on the
    node's clock, else (status name, reason): ``stale`` (not to be published),
    ``rejected_workspace``, ``rejected_limits`` or ``too_late`` (see the module doc). A goal
    of any other status passes with its own status name and reason."""
    if goal.status != StrikeGoal.STATUS_OK:
        name = STATUS_NAMES.get(goal.status, str(goal.status))
        return name, goal.reason
    if not (isinstance(now, (int, float)) and math.isfinite(now)):
        raise ValueError(f'now must be a finite number, got {now!r}')
    status, reason = workspace.check_age(from_time(goal.header.stamp), now)
    if status != STATUS_OK:
        return status, reason
    if goal.header.frame_id != frame_id:
        return STATUS_REJECTED_LIMITS, (f'goal frame_id {goal.header.frame_id!r} is not '
                                        f'{frame_id!r}')
    pose = goal.racket_pose
    o = pose.orientation
    q = np.array([o.x, o.y, o.z, o.w], dtype=float)
    fields = (('racket_pose.position', _vec(pose.position)), ('racket_pose.orientation', q),
              ('racket_velocity', _vec(goal.racket_velocity)),
              ('racket_angular_velocity', _vec(goal.racket_angular_velocity)),
              ('hit_point', _vec(goal.hit_point)))
    for name, value in fields:
        if not np.all(np.isfinite(value)):
            return STATUS_REJECTED_LIMITS, f'goal field {name} is not finite: {value.tolist()}'
    if not abs(float(np.linalg.norm(q)) - 1.0) <= QUATERNION_TOLERANCE:
        return STATUS_REJECTED_LIMITS, (f'racket orientation is not a unit quaternion '
                                        f'(norm {float(np.linalg.norm(q)):.6f})')
    centre, hit = fields[0][1], fields[4][1]
    for point, what in ((centre, 'racket centre'), (hit, 'hit point')):
        status, reason = workspace.check_point(point, what)
        if status != STATUS_OK:
            return status, reason
    normal = racket_normal_from_quaternion(q)
    off = float(np.linalg.norm(centre + ball_radius * normal - hit))
    if not off <= HIT_POINT_TOLERANCE:
        return STATUS_REJECTED_LIMITS, (f'hit point {off:.4f} m from the ball centre the '
                                        f'racket pose implies')
    for status, reason in (workspace.check_angles(*racket_angles_from_quaternion(q)),
                           workspace.check_speed(fields[2][1])):
        if status != STATUS_OK:
            return status, reason
    t_hit, deadline = from_time(goal.hit_time), from_time(goal.deadline)
    hit_ns = goal.hit_time.sec * _NS + goal.hit_time.nanosec
    deadline_ns = goal.deadline.sec * _NS + goal.deadline.nanosec
    if not deadline_ns <= hit_ns - round(workspace.lead_time * _NS) + TIME_TOLERANCE_NS:
        return STATUS_TOO_LATE, (f'goal deadline {deadline:.3f} s is later than hit time '
                                 f'{t_hit:.3f} s - lead time {workspace.lead_time:.3f} s')
    if now > deadline:
        return STATUS_TOO_LATE, (f'too late by {(now - deadline) * 1e3:.0f} ms: the goal '
                                 f'is due by {deadline:.3f} s, now {now:.3f} s')
    return workspace.check_time(t_hit, now)
