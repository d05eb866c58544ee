"""Conversions between pp_racket's core types and messages (no rclpy needed).

In: pp_msgs/PredictedTrajectory -> :class:`~pp_racket.base.StrikeRequest`, and the
landing target (geometry_msgs/PointStamped). Out: pp_msgs/StrikeGoal, and the standard
pair a driver can use without pp_msgs, geometry_msgs/PoseStamped (the racket pose,
stamped with the hit time) and geometry_msgs/TwistStamped (the racket velocity, angular
part zero, stamped with the hit time).

The strike request gets the incoming ball's vertical acceleration (paper 004's a_iz) from
the finite difference of the predicted velocities at the strike, and its incoming spin
from the source that ``spin_source`` (:data:`SPIN_SOURCES`) names:

* ``auto`` (the default): the prediction's own ``strike_spin`` when ``strike_spin_valid``
  (only ``physics/ekf`` gives one: its filter's spin state carried to the strike), else
  the estimate;
* ``prediction``: the prediction's spin only (unknown when it gives none);
* ``estimate``: the spin perpendicular to the velocity that the predictor's own flight
  model implies at the strike: the same finite difference, the flight model (gravity,
  drag, Magnus) inverted with the planner's nominal ball. That works for every predictor;
* ``none``: the spin unknown.

:func:`strike_request` also says which source the request's spin came from
(:data:`SPIN_USED`). The spin matters: the launcher's strokes carry 100-400 rad/s, and
r w (2-8 m/s) is of the order of the ball's speed in the racket's tangential impact.

Goal statuses: pp_racket.workspace names them (``STATUSES``); :data:`STATUS_CODES` maps
each name onto pp_msgs/StrikeGoal's STATUS_* constant, :data:`STATUS_NAMES` back (every
code by its constant's name, ``STATUS_UNSET`` included).
"""

import math
from typing import Optional, Tuple

import numpy as np
from geometry_msgs.msg import Point, PointStamped, PoseStamped, TwistStamped, Vector3

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import PredictedTrajectory, StrikeGoal
from pp_physics.hit import choose_hit, HIT, HitBox, HitPolicy, POLICY_PLANE
from pp_physics.params import BallParams, GRAVITY
from pp_physics.racket_pose import racket_centre, racket_quaternion
from pp_racket.base import RacketPlan, StrikeRequest
from pp_racket.workspace import STATUSES
from pp_common.message_types import constant_names

#: [s] a finite-difference pair of predicted velocities must lie this close to the strike
A_Z_WINDOW = 0.05
#: [m/s^2] a vertical acceleration further than this from -g is taken for a bad estimate
#: (drag and Magnus of a played ball stay well within it; a pair across a bounce does not)
A_Z_PLAUSIBLE = 3.0 * GRAVITY

_BALL = BallParams()

#: where the planner's incoming spin comes from (see the module doc)
SPIN_AUTO, SPIN_PREDICTION, SPIN_ESTIMATE, SPIN_NONE = 'auto', 'prediction', 'estimate', 'none'
SPIN_SOURCES = (SPIN_AUTO, SPIN_PREDICTION, SPIN_ESTIMATE, SPIN_NONE)
#: the sources a request's spin can have come from (``none``: the spin is unknown)
SPIN_USED = (SPIN_PREDICTION, SPIN_ESTIMATE, SPIN_NONE)

#: pp_racket.workspace's status names -> pp_msgs/StrikeGoal STATUS_* codes
STATUS_CODES = {name: getattr(StrikeGoal, f'STATUS_{name.upper()}') for name in STATUSES}
#: every StrikeGoal STATUS_* code -> its name in lower case (``unset``, ``ok``, ...)
STATUS_NAMES = constant_names(StrikeGoal, 'STATUS_')


def _vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def _point(p) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _vector(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def strike_acceleration(msg: PredictedTrajectory, t_hit: Optional[float] = None
                        ) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """(acceleration (3,) [m/s^2], velocity (3,) [m/s]) of the ball at the strike, from
    the predicted velocities: the finite difference of ``velocities`` (flat, x0 y0 z0 x1
    ...) over ``sample_times`` of the consecutive pair nearest the strike time (or
    ``t_hit`` [s], same clock as the stamp) after the bounce, and the mean velocity of
    that pair. None when the velocities are not 3 values
    per sample time, or there is no pair within ``A_Z_WINDOW`` whose vertical acceleration
    lies within ``A_Z_PLAUSIBLE`` of -g (a pair across a bounce)."""
    times = np.asarray(msg.sample_times, dtype=float)
    if len(msg.velocities) != 3 * len(times) or len(times) < 2:
        return None
    vel = np.asarray(msg.velocities, dtype=float).reshape(-1, 3)
    t0 = from_time(msg.header.stamp)
    t_strike = (from_time(msg.strike_time) if t_hit is None else t_hit) - t0
    t_bounce = from_time(msg.bounce_time) - t0 if msg.bounce_valid else -math.inf
    best, out = math.inf, None
    for k in range(len(times) - 1):
        ta, tb = times[k], times[k + 1]
        if not tb > ta or ta < t_bounce - 1e-9:
            continue
        dist = abs(0.5 * (ta + tb) - t_strike)
        if dist < best and dist <= A_Z_WINDOW:
            a = (vel[k + 1] - vel[k]) / (tb - ta)
            if np.all(np.isfinite(a)) and abs(a[2] + GRAVITY) <= A_Z_PLAUSIBLE:
                best, out = dist, (a, 0.5 * (vel[k] + vel[k + 1]))
    return out


def strike_acceleration_z(msg: PredictedTrajectory) -> float:
    """The ball's vertical acceleration at the strike [m/s^2] (:func:`strike_acceleration`),
    -g when the prediction gives none."""
    est = strike_acceleration(msg)
    return -GRAVITY if est is None else float(est[0][2])


def spin_from_acceleration(velocity, acceleration, ball: BallParams = _BALL) -> np.ndarray:
    """The spin [rad/s] perpendicular to the velocity that the flight model (gravity,
    quadratic drag, Magnus: a = g - k_d |v| v + k_m (w x v)) needs for `acceleration` at
    `velocity`; the spin along the velocity has no Magnus force and reads as zero."""
    v = np.asarray(velocity, dtype=float)
    a = np.asarray(acceleration, dtype=float)
    vv = float(np.dot(v, v))
    if not vv > 0.0 or ball.k_m == 0.0:
        raise ValueError('velocity must be non-zero (and the ball must have a Magnus force)')
    magnus = a - np.array([0.0, 0.0, -ball.gravity]) + ball.k_d * math.sqrt(vv) * v
    return np.cross(v, magnus) / (ball.k_m * vv)


def check_spin_source(spin_source: str) -> str:
    """`spin_source` if it is one of :data:`SPIN_SOURCES`, else ValueError naming them."""
    if spin_source not in SPIN_SOURCES:
        raise ValueError(f'spin_source {spin_source!r} is not one of {list(SPIN_SOURCES)}')
    return spin_source


def predicted_spin(msg: PredictedTrajectory) -> Optional[np.ndarray]:
    """The prediction's own spin at the strike [rad/s] when ``strike_spin_valid``, else
    None. ValueError when it is flagged valid but not finite."""
    if not msg.strike_spin_valid:
        return None
    w = _vec(msg.strike_spin)
    if not np.all(np.isfinite(w)):
        raise ValueError(f'strike_spin is not finite: {w.tolist()}')
    return w


def strike_sigma(msg: PredictedTrajectory) -> Optional[float]:
    """The standard deviation of the prediction's strike point [m]: the square root of the
    largest eigenvalue of ``strike_point_covariance`` (row-major x, y, z), or None when it
    is unknown (all zeros). ValueError when it is not finite or not symmetric."""
    cov = np.asarray(msg.strike_point_covariance, dtype=float).reshape(3, 3)
    if not np.any(cov):
        return None
    if not np.all(np.isfinite(cov)):
        raise ValueError('strike_point_covariance is not finite')
    if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-15):
        raise ValueError('strike_point_covariance is not symmetric')
    return float(np.sqrt(max(float(np.linalg.eigvalsh(cov)[-1]), 0.0)))


def planner_hit(msg: PredictedTrajectory, box: HitBox, policy: Optional[HitPolicy],
                t_min: Optional[float] = None):
    """The hit the planner chooses on a prediction's sampled flight: None to take the
    prediction's own (``policy`` None; a prediction that does not say how it chose, empty
    ``hit_policy``; one that chose by the same policy in the same box: its hit comes with
    its covariance), else the :class:`~pp_physics.hit.HitChoice` of ``policy`` in ``box``
    on the samples after the predicted bounce (pp_physics.hit.choose_hit). Where the
    samples give none, the prediction's own hit if it has one (None), else False (no
    strike). ``t_min`` [s]: the earliest hit the robot can make (now + its lead time):
    a prediction's own hit before it is chosen again from ``t_min`` on (the earliest
    reachable point of the policy). ValueError names malformed samples."""
    if policy is None or not msg.hit_policy:
        return None
    early = (t_min is not None and msg.strike_valid
             and from_time(msg.strike_time) < t_min)
    if _same_hit(msg, box, policy) and not early:
        return None
    times = np.asarray(msg.sample_times, dtype=float)
    if not msg.bounce_valid or len(times) < 2:
        return None if msg.strike_valid else False
    t0 = from_time(msg.header.stamp)
    points = np.asarray(msg.positions, dtype=float).reshape(-1, 3) \
        if len(msg.positions) == 3 * len(times) else None
    if points is None:
        raise ValueError(f'positions must hold 3 values per sample time ({len(times)}), '
                         f'got {len(msg.positions)}')
    vel = np.asarray(msg.velocities, dtype=float).reshape(-1, 3) \
        if len(msg.velocities) == 3 * len(times) else None
    if not (np.all(np.isfinite(points)) and np.all(np.isfinite(times))):
        raise ValueError('the sampled flight is not finite')
    status, choice = choose_hit(times + t0, points, vel, from_time(msg.bounce_time), box,
                                policy, t_min)
    if status == HIT and choice.velocity is not None:
        return choice
    return None if msg.strike_valid else False


def _same_hit(msg: PredictedTrajectory, box: HitBox, policy: HitPolicy) -> bool:
    if msg.hit_policy != policy.name:
        return False
    if policy.name == POLICY_PLANE:
        return abs(msg.strike_plane_x - policy.plane_x) < 1e-9
    return (abs(msg.hit_height - policy.height) < 1e-9
            and np.allclose(list(msg.hit_box), box.as_list(), atol=1e-9))


def strike_request(msg: PredictedTrajectory, target, ball: BallParams = _BALL,
                   spin_source: str = SPIN_AUTO, hit=None
                   ) -> Tuple[Optional[StrikeRequest], str]:
    """(request, spin used) of a prediction to land on `target`: hit point =
    strike_point, incoming velocity = strike_velocity, t_hit = strike_time, a_z from the
    predicted velocities around the strike (:func:`strike_acceleration`; -g without
    them), and the incoming spin from `spin_source` (see the module doc; the estimate by
    :func:`spin_from_acceleration` with the nominal `ball`). The spin used is one of
    :data:`SPIN_USED` (``none``: the spin is unknown, None). (None, ``none``) when the
    prediction has no strike (strike_valid false). ValueError names a malformed field or
    an unknown `spin_source`. ``hit``: the planner's own hit (:func:`planner_hit`: a
    HitChoice replaces the strike's time, point and velocity; False: no strike; None:
    the prediction's)."""
    check_spin_source(spin_source)
    if hit is False or (hit is None and not msg.strike_valid):
        return None, SPIN_NONE
    own = hit
    if own is not None:
        hit, vel = np.asarray(own.point, dtype=float), np.asarray(own.velocity, dtype=float)
    else:
        hit, vel = _vec(msg.strike_point), _vec(msg.strike_velocity)
    if not np.all(np.isfinite(hit)):
        raise ValueError(f'strike_point is not finite: {hit.tolist()}')
    if not np.all(np.isfinite(vel)):
        raise ValueError(f'strike_velocity is not finite: {vel.tolist()}')
    if not np.any(vel):
        raise ValueError('strike_velocity is zero')
    t_hit = from_time(msg.strike_time) if own is None else float(own.t)
    if not t_hit > 0.0:
        raise ValueError('strike_time is zero')
    est = strike_acceleration(msg, t_hit)
    a_z = -GRAVITY if est is None else float(est[0][2])
    w, used = None, SPIN_NONE
    if spin_source in (SPIN_AUTO, SPIN_PREDICTION):
        w = predicted_spin(msg)
        used = SPIN_NONE if w is None else SPIN_PREDICTION
    if w is None and spin_source in (SPIN_AUTO, SPIN_ESTIMATE) and est is not None:
        w, used = spin_from_acceleration(est[1], est[0], ball), SPIN_ESTIMATE
    return StrikeRequest(hit_point=hit, ball_velocity=vel, target=target,
                         ball_acceleration_z=a_z, ball_spin=w, t_hit=t_hit), used


def target_from_msg(msg: PointStamped, frame_id: str) -> Optional[np.ndarray]:
    """The target point of a PointStamped in `frame_id`, or None (a NaN coordinate: clear
    the override). ValueError for another frame; the caller checks the point itself."""
    p = _vec(msg.point)
    if np.any(np.isnan(p)):
        return None
    if msg.header.frame_id != frame_id:
        raise ValueError(f'target frame_id {msg.header.frame_id!r} is not {frame_id!r}')
    return p


def goal_to_msg(stamp: float, frame_id: str, trajectory_id: int, goal_id: int,
                planner: str, status: int, reason: str = '',
                request: Optional[StrikeRequest] = None, plan: Optional[RacketPlan] = None,
                lead_time: float = 0.0, ball_radius: float = 0.02) -> StrikeGoal:
    """A StrikeGoal. `stamp` [s] is that of the prediction planned from (the node's clock
    for a cancel). With `request` (strike_valid): hit time, deadline (hit time -
    `lead_time`), hit point, ball velocity and target. With `plan`: the racket pose (centre
    = hit point - r n, orientation of the racket frame of normal n), velocity and the
    predicted landing (predicted_landing_valid when the planner gives a finite one).
    Without a plan the pose is the identity at the origin and the velocities zero; such a
    goal is never STATUS_OK. `status` is a StrikeGoal STATUS_* constant other than
    STATUS_UNSET."""
    if status not in STATUS_NAMES or status == StrikeGoal.STATUS_UNSET:
        raise ValueError(f'status {status!r} is not a StrikeGoal STATUS_* constant to send')
    if status == StrikeGoal.STATUS_OK and (plan is None or request is None):
        raise ValueError('status: a STATUS_OK goal needs a request and a plan')
    msg = StrikeGoal()
    msg.header.stamp = to_time(stamp)
    msg.header.frame_id = frame_id
    msg.trajectory_id = int(trajectory_id)
    msg.goal_id = int(goal_id)
    msg.planner = planner
    msg.status = int(status)
    msg.reason = reason
    msg.racket_pose.orientation.w = 1.0
    if request is not None:
        msg.strike_valid = True
        msg.hit_time = to_time(request.t_hit)
        msg.deadline = to_time(max(0.0, request.t_hit - lead_time))
        msg.hit_point = _point(request.hit_point)
        msg.ball_velocity = _vector(request.ball_velocity)
        msg.target_point = _point(request.target)
    if plan is not None and request is not None:
        centre = racket_centre(request.hit_point, plan.normal, ball_radius)
        q = racket_quaternion(plan.normal)
        msg.racket_pose.position = _point(centre)
        o = msg.racket_pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in q)
        msg.racket_velocity = _vector(plan.racket_velocity)
        landing = np.asarray(plan.predicted_landing, dtype=float)
        if landing.shape == (3,) and np.all(np.isfinite(landing)):
            msg.predicted_landing_valid = True
            msg.predicted_landing_point = _point(landing)
    return msg


def cancel_goal(stamp: float, frame_id: str, trajectory_id: int, goal_id: int,
                planner: str, reason: str, request: Optional[StrikeRequest] = None,
                lead_time: float = 0.0) -> StrikeGoal:
    """A STATUS_CANCELLED goal withdrawing every earlier goal of the trajectory."""
    return goal_to_msg(stamp, frame_id, trajectory_id, goal_id, planner,
                       StrikeGoal.STATUS_CANCELLED, reason, request, None, lead_time)


def pose_pair(goal: StrikeGoal) -> Tuple[PoseStamped, TwistStamped]:
    """The standard pair of a goal: PoseStamped (racket pose) and TwistStamped (racket
    velocity, angular zero), both stamped with the hit time in the goal's frame."""
    pose = PoseStamped()
    pose.header.stamp = goal.hit_time
    pose.header.frame_id = goal.header.frame_id
    pose.pose = goal.racket_pose
    twist = TwistStamped()
    twist.header = pose.header
    twist.twist.linear = goal.racket_velocity
    return pose, twist
