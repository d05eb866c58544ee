"""Conversions between pp_sim's core types and pp_msgs messages (no rclpy needed).

Statuses and outcomes are mapped by the names of the messages' constants, never by their
numbers: :data:`GOAL_STATUS` (StrikeGoal STATUS_* -> the world's status names; STATUS_UNSET
is no status: such a goal is refused) and :data:`OUTCOME_CODES` (the referee's outcomes ->
RefereeResult OUTCOME_*). A verdict's unknown numbers (NaN in the core) go out as unset
fields with their *_valid flag false. The truth goes out both per sample (BallState) and
in batches for the cameras (pp_msgs/BallTruthBatch, flat arrays: :func:`truth_batch_to_msg`,
:func:`truth_batch_from_msg`).
"""

import math
from typing import Sequence

import numpy as np
from geometry_msgs.msg import Point, Vector3

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallState, BallTruthBatch, RefereeResult, StrikeGoal
from pp_physics.params import BallParams
from pp_physics.racket_pose import hit_point_of, racket_normal_from_quaternion
from pp_sim.referee import OUTCOME_NAMES, StrikeCommand, Verdict
from pp_sim.truth_batch import TruthBatch
from pp_sim.world import Goal, GOAL_CANCELLED, GOAL_OK, TruthSample

#: pp_msgs/StrikeGoal status codes as the world's status names
GOAL_STATUS = {
    StrikeGoal.STATUS_OK: GOAL_OK,
    StrikeGoal.STATUS_REJECTED_WORKSPACE: 'rejected_workspace',
    StrikeGoal.STATUS_REJECTED_LIMITS: 'rejected_limits',
    StrikeGoal.STATUS_NO_SOLUTION: 'no_solution',
    StrikeGoal.STATUS_TOO_LATE: 'too_late',
    StrikeGoal.STATUS_CANCELLED: GOAL_CANCELLED,
}


#: the referee's outcomes as pp_msgs/RefereeResult OUTCOME_* codes (by name)
OUTCOME_CODES = {code: getattr(RefereeResult, f'OUTCOME_{name.upper()}')
                 for code, name in OUTCOME_NAMES.items()}


def _all_finite(values) -> bool:
    return values is not None and bool(np.all(np.isfinite(np.asarray(values, dtype=float))))


def point(p) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def vector(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def truth_to_msg(s: TruthSample, frame_id: str) -> BallState:
    """A true ball state as a BallState (spin known, covariance zero = exact)."""
    msg = BallState()
    msg.header.stamp = to_time(s.t)
    msg.header.frame_id = frame_id
    msg.trajectory_id = int(s.traj_id)
    msg.position = point(s.p)
    msg.velocity = vector(s.v)
    msg.velocity_valid = True
    msg.spin = vector(s.w)
    msg.spin_valid = True
    return msg


def stamp_seconds(t: float) -> float:
    """`t` [s] rounded to the nanosecond, as a header stamp carries it."""
    return from_time(to_time(t))


def truth_batch_to_msg(samples: Sequence[TruthSample], frame_id: str) -> BallTruthBatch:
    """Consecutive true ball states (at least one) as one BallTruthBatch: stamp = the last
    sample's, each sample time to the nanosecond as its BallState stamp, no spin."""
    if not samples:
        raise ValueError('samples: a batch holds at least one sample')
    msg = BallTruthBatch()
    msg.header.stamp = to_time(samples[-1].t)
    msg.header.frame_id = frame_id
    msg.sample_times = np.array([stamp_seconds(s.t) for s in samples], dtype=np.float64)
    msg.trajectory_id = np.array([s.traj_id for s in samples], dtype=np.uint32)
    msg.positions = np.ascontiguousarray(np.ravel([s.p for s in samples]), dtype=np.float64)
    msg.velocities = np.ascontiguousarray(np.ravel([s.v for s in samples]), dtype=np.float64)
    return msg


def truth_batch_from_msg(msg: BallTruthBatch) -> TruthBatch:
    """A BallTruthBatch as the camera's TruthBatch; ValueError names a field that is empty,
    of the wrong length, not finite, or whose times go back."""
    n = len(msg.sample_times)
    for name in ('trajectory_id', 'positions', 'velocities'):
        want = n if name == 'trajectory_id' else 3 * n
        got = len(getattr(msg, name))
        if got != want:
            raise ValueError(f'{name}: {got} values for {n} samples (expected {want})')
    return TruthBatch(t=np.asarray(msg.sample_times, dtype=float),
                      traj_id=np.asarray(msg.trajectory_id, dtype=np.int64),
                      p=np.asarray(msg.positions, dtype=float).reshape(-1, 3),
                      v=np.asarray(msg.velocities, dtype=float).reshape(-1, 3))


def verdict_to_msg(v: Verdict, frame_id: str) -> RefereeResult:
    """The referee's verdict as a RefereeResult: the executed goal's id, hit_distance, the
    landing point, the target and the landing error each set (with its flag) only where
    the verdict has a finite one."""
    msg = RefereeResult()
    msg.header.stamp = to_time(v.t)
    msg.header.frame_id = frame_id
    msg.trajectory_id = int(v.traj_id)
    msg.outcome = OUTCOME_CODES[v.outcome]
    msg.detail = v.detail
    msg.hit = bool(v.hit)
    if v.goal_id >= 0:
        msg.goal_valid = True
        msg.goal_id = int(v.goal_id)
    if math.isfinite(v.hit_distance):
        msg.hit_distance_valid = True
        msg.hit_distance = float(v.hit_distance)
    msg.cleared_net = bool(v.cleared_net)
    msg.landed_on_opponent_half = bool(v.landed_on_opponent_half)
    if _all_finite(v.landing_point):
        msg.landing_valid = True
        msg.landing_point = point(v.landing_point)
    if _all_finite(v.target):
        msg.target_valid = True
        msg.target_point = point(v.target)
    if msg.landing_valid and msg.target_valid and math.isfinite(v.landing_error):
        msg.landing_error = float(v.landing_error)
    return msg


def _finite(name: str, values) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} is not finite: {tuple(float(x) for x in arr)}')
    return arr


def truth_from_msg(msg: BallState) -> TruthSample:
    """A true ball state (the sim's ``ball/truth``) as a TruthSample: stamp [s], trajectory
    id, position [m], velocity [m/s] and spin [rad/s] (zero unless ``spin_valid``);
    ValueError names a field that is not finite."""
    p, v, w = msg.position, msg.velocity, msg.spin
    spin = (w.x, w.y, w.z) if msg.spin_valid else (0.0, 0.0, 0.0)
    return TruthSample(t=from_time(msg.header.stamp), traj_id=int(msg.trajectory_id),
                       p=_finite('position', (p.x, p.y, p.z)),
                       v=_finite('velocity', (v.x, v.y, v.z)), w=_finite('spin', spin))


def goal_to_command(msg: StrikeGoal, ball_radius: float = BallParams().radius
                    ) -> StrikeCommand:
    """An OK StrikeGoal as the referee's StrikeCommand; ValueError names a bad field.

    The racket centre is racket_pose.position, the face normal the x axis of
    racket_pose.orientation (a unit quaternion), and the ball centre the racket expects is
    the centre + r n (`ball_radius` r: the ball touches the face at the racket centre).
    """
    if msg.status != StrikeGoal.STATUS_OK:
        raise ValueError(f'status is {msg.status}, not STATUS_OK ({msg.reason})')
    if not msg.strike_valid:
        raise ValueError('strike_valid is false: a STATUS_OK goal names its hit time, hit '
                         'point and target')
    pose = msg.racket_pose
    centre = _finite('racket_pose.position', (pose.position.x, pose.position.y,
                                              pose.position.z))
    q = pose.orientation
    quat = _finite('racket_pose.orientation', (q.x, q.y, q.z, q.w))
    try:
        normal = racket_normal_from_quaternion(quat)
    except ValueError as exc:
        raise ValueError(f'racket_pose.orientation: {exc}') from exc
    lin = msg.racket_velocity
    vel = _finite('racket_velocity', (lin.x, lin.y, lin.z))
    ang = msg.racket_angular_velocity
    omega = _finite('racket_angular_velocity', (ang.x, ang.y, ang.z))
    t_hit = from_time(msg.hit_time)
    deadline = from_time(msg.deadline)
    if deadline > t_hit:
        raise ValueError(f'deadline {deadline:.3f} s is after hit_time {t_hit:.3f} s')
    tgt = msg.target_point
    hit = hit_point_of(centre, normal, ball_radius)
    return StrikeCommand(t=t_hit, hit_point=tuple(float(x) for x in hit),
                         orientation=tuple(float(x) for x in normal),
                         racket_velocity=tuple(float(x) for x in vel),
                         target=(float(tgt.x), float(tgt.y), float(tgt.z)),
                         racket_angular_velocity=tuple(float(x) for x in omega))


def goal_from_msg(msg: StrikeGoal, ball_radius: float = BallParams().radius) -> Goal:
    """A StrikeGoal as the world's Goal (the command only for STATUS_OK); ValueError names
    a bad field."""
    if msg.status == StrikeGoal.STATUS_UNSET:
        raise ValueError('status is STATUS_UNSET (a goal nobody set): never executed')
    if msg.status not in GOAL_STATUS:
        raise ValueError(f'status {msg.status} is not a StrikeGoal STATUS_* constant')
    status = GOAL_STATUS[msg.status]
    command = goal_to_command(msg, ball_radius) if status == GOAL_OK else None
    return Goal(traj_id=int(msg.trajectory_id), goal_id=int(msg.goal_id), status=status,
                deadline=from_time(msg.deadline), command=command, reason=msg.reason)
