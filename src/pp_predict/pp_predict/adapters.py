"""Conversions between pp_predict's core types and pp_msgs messages (no rclpy needed).

A BallState's ``position_covariance`` (row-major 3 x 3, [m^2]) is read by
:func:`state_covariance_from_msg`: all zeros is the sentinel for unknown (None); a field
that is not finite, not symmetric or not positive semi-definite
(:func:`pp_predict.measurement.covariance_problem`) is malformed and raises ValueError naming
the problem. The predictor node keeps such a state, predicts from it with the default
observation noise (as for an unknown covariance), counts it and logs a throttled warning.
"""

from typing import Optional

import numpy as np
from geometry_msgs.msg import Point, Vector3
from numpy.typing import ArrayLike

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallState, PredictedTrajectory
from pp_predict.base import Prediction
from pp_predict.measurement import covariance_problem


def _vector(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def state_from_msg(msg: BallState):
    """(trajectory_id, t [s], position (3,), velocity (3,) [m/s] or None if not valid);
    ValueError names a malformed field (a stamp's nanosec beyond a second, a non-finite
    position, or a non-finite velocity, spin or reprojection error where valid)."""
    if not 0 <= msg.header.stamp.nanosec < 1_000_000_000:
        raise ValueError(f'header.stamp.nanosec {msg.header.stamp.nanosec} is not below 1e9')
    p = _vector(msg.position)
    if not np.all(np.isfinite(p)):
        raise ValueError(f'position is not finite: {p.tolist()}')
    velocity = _vector(msg.velocity) if msg.velocity_valid else None
    for name, value in (('velocity', velocity),
                        ('spin', _vector(msg.spin) if msg.spin_valid else None),
                        ('reprojection_error', msg.reprojection_error
                         if msg.reprojection_error_valid else None)):
        if value is not None and not np.all(np.isfinite(value)):
            raise ValueError(f'{name} is not finite: {np.asarray(value).tolist()}')
    return int(msg.trajectory_id), from_time(msg.header.stamp), p, velocity


def state_covariance_from_msg(msg: BallState) -> Optional[np.ndarray]:
    """The (3, 3) position covariance [m^2] of a BallState, None if unknown (all zeros);
    ValueError names the problem of a malformed one."""
    c = np.array(msg.position_covariance, dtype=float)
    if c.shape != (9,):
        raise ValueError(f'position_covariance must have 9 entries, got {c.size}')
    if not c.any():
        return None
    c = c.reshape(3, 3)
    with np.errstate(over='ignore', invalid='ignore'):   # huge entries: a problem found,
        problem = covariance_problem(c)                  # not a numpy warning on stderr
    if problem is not None:
        raise ValueError(f'position_covariance is {problem}')
    return c


def prediction_problem(pred: Prediction) -> Optional[str]:
    """None if every number a PredictedTrajectory would carry from ``pred`` is finite, else
    which is not (a prediction that overflowed is not published)."""
    parts = [('points', pred.points), ('sample_times', pred.sample_times),
             ('velocities', pred.velocities), ('strike_covariance', pred.strike_covariance),
             ('strike_spin', pred.strike_spin),
             ('strike_spin_covariance', pred.strike_spin_covariance)]
    for name, event in (('bounce', pred.bounce), ('strike', pred.strike)):
        if event is not None:
            parts += [(f'{name}.t', event.t), (f'{name}.point', event.point),
                      (f'{name}.velocity', event.velocity)]
    for name, value in parts:
        if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=float))):
            return f'{name} is not finite'
    if pred.strike is not None and pred.strike.velocity is None:
        return 'strike.velocity is missing'
    return None


def flat(values: ArrayLike) -> np.ndarray:
    """An (N, 3) array (or anything of 3 N numbers) as the flat float64 array x0 y0 z0
    x1 ... of a PredictedTrajectory's ``positions`` / ``velocities``."""
    return np.ascontiguousarray(values, dtype=np.float64).reshape(-1)


def samples(values, name: str = 'positions') -> np.ndarray:
    """A flat ``positions`` / ``velocities`` array (x0 y0 z0 x1 ...) as (N, 3); ValueError
    names the field when its length is not a multiple of 3."""
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1 or arr.size % 3:
        raise ValueError(f'{name} must hold 3 N values (x0 y0 z0 x1 ...), got {arr.size}')
    return arr.reshape(-1, 3)


def prediction_to_msg(pred: Prediction, header, trajectory_id: int, strike_x: float,
                      processing_time: float, hit=None) -> PredictedTrajectory:
    """A Prediction as a PredictedTrajectory, stamped like the latest state used;
    ``processing_time`` [s] is the predictor's compute time; ``hit``: the
    pp_predict.hit.HitChooser that chose its hit (its box and height go with it)."""
    msg = PredictedTrajectory()
    msg.header = header
    msg.trajectory_id = int(trajectory_id)
    msg.predictor = pred.predictor
    msg.observations_used = int(pred.observations_used)
    msg.sample_times = np.asarray(pred.sample_times, dtype=np.float64) - float(pred.t_ref)
    msg.positions = flat(pred.points)
    if pred.velocities is not None:
        msg.velocities = flat(pred.velocities)
    msg.strike_plane_x = float(strike_x)
    if pred.bounce is not None:
        msg.bounce_valid = True
        msg.bounce_time = to_time(pred.bounce.t)
        b = pred.bounce.point
        msg.bounce_point = Point(x=float(b[0]), y=float(b[1]), z=float(b[2]))
    if pred.strike is not None:
        msg.strike_valid = True
        msg.strike_time = to_time(pred.strike.t)
        s = pred.strike.point
        msg.strike_point = Point(x=float(s[0]), y=float(s[1]), z=float(s[2]))
        if pred.strike.velocity is not None:
            v = pred.strike.velocity
            msg.strike_velocity = Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))
    if pred.strike_covariance is not None:
        msg.strike_point_covariance = flat(pred.strike_covariance)
    if pred.strike is not None and pred.strike_spin is not None:
        w = pred.strike_spin
        msg.strike_spin_valid = True
        msg.strike_spin = Vector3(x=float(w[0]), y=float(w[1]), z=float(w[2]))
        if pred.strike_spin_covariance is not None:
            msg.strike_spin_covariance = flat(pred.strike_spin_covariance)
    msg.hit_policy = pred.hit_policy
    if hit is not None and pred.hit_policy != 'plane':
        msg.hit_box = [float(v) for v in hit.box.as_list()]
        msg.hit_height = float(hit.policy.height)
    if pred.hit_probability is not None:
        msg.hit_probability_valid = True
        msg.hit_probability = float(pred.hit_probability)
    msg.processing_time = float(processing_time)
    return msg
