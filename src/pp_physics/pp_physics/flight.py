"""Ball flight: gravity, quadratic drag and the Magnus force, integrated with fixed-step RK4.

The model (paper 002, Eq. 16; paper 003, Eq. 1 up to the sign convention of the cross
product) is::

    dp/dt = v
    dv/dt = g - k_d |v| v + k_m (w x v),      g = (0, 0, -gravity)
    dw/dt = -spin_decay w

with w the spin vector (right-hand rule, [rad/s]). Functions accept one ball (shape (3,)) or
many balls at once (shape (N, 3)). :func:`rk4_stages` is the one implementation of the RK4
stage arithmetic: the numpy step, the scalar fast path and other flight models call it with
their own acceleration.
"""

import math
from typing import Any, Callable, Optional, Tuple

import numpy as np

from pp_physics.params import BallParams

Vec = np.ndarray


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _vec3(name: str, value: np.ndarray) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape[-1:] != (3,):
        raise ValueError(f'{name} must have shape (3,) or (N, 3), got {arr.shape}')
    return arr


def acceleration(v: Vec, w: Vec, ball: BallParams) -> Vec:
    """Acceleration g - k_d |v| v + k_m (w x v) [m/s^2].

    Args:
        v: velocity, (3,) or (N, 3) [m/s].
        w: spin, same shape as ``v`` or broadcastable to it [rad/s].
        ball: aerodynamic constants.
    """
    v = _vec3('v', v)
    w = _vec3('w', w)
    speed = np.sqrt(np.sum(v * v, axis=-1, keepdims=True))
    acc = -ball.k_d * speed * v + ball.k_m * _cross(w, v)
    acc[..., 2] -= ball.gravity
    return acc


def rk4_step(p: Vec, v: Vec, w: Vec, dt: float, ball: BallParams) -> Tuple[Vec, Vec, Vec]:
    """One classical fourth-order Runge-Kutta step of length ``dt`` [s].

    The spin follows its exact solution w(t) = w(0) exp(-spin_decay t) inside the step, so the
    stages use the spin at their own time. Returns new (p, v, w); inputs are not modified.
    The stages are :func:`rk4_stages` on the coordinate arrays.
    """
    p = _vec3('p', p)
    v = _vec3('v', v)
    w = _vec3('w', w)
    decay_half = math.exp(-ball.spin_decay * 0.5 * dt)
    w_half = w * decay_half
    w_end = w_half * decay_half
    out = rk4_stages(p[..., 0], p[..., 1], p[..., 2], v[..., 0], v[..., 1], v[..., 2], dt,
                     _acc_array, (w, ball), (w_half, ball), (w_end, ball))
    return np.stack(out[0:3], axis=-1), np.stack(out[3:6], axis=-1), w_end


def propagate(p: Vec, v: Vec, w: Vec, duration: float, ball: BallParams,
              dt: float = 0.0005) -> Tuple[Vec, Vec, Vec]:
    """Free flight over ``duration`` [s] with RK4 steps of at most ``dt`` (no contacts).

    The last step is shortened so that the end time is hit exactly.
    """
    if duration < 0.0:
        raise ValueError(f'duration must be >= 0, got {duration}')
    if dt <= 0.0:
        raise ValueError(f'dt must be > 0, got {dt}')
    p = _vec3('p', p).copy()
    v = _vec3('v', v).copy()
    w = _vec3('w', w).copy()
    n = int(math.ceil(duration / dt - 1e-9))
    for _ in range(n):
        h = min(dt, duration)
        p, v, w = rk4_step(p, v, w, h, ball)
        duration -= h
    return p, v, w


def _acc_array(vx: np.ndarray, vy: np.ndarray, vz: np.ndarray,
               k: Tuple[np.ndarray, BallParams]) -> Tuple[np.ndarray, ...]:
    """:func:`acceleration` on coordinate arrays; ``k`` = (spin, ball) of the stage."""
    a = acceleration(np.stack([vx, vy, vz], axis=-1), k[0], k[1])
    return a[..., 0], a[..., 1], a[..., 2]


AccelerationFn = Callable[[Any, Any, Any, Any], Tuple[Any, Any, Any]]


def rk4_stages(px, py, pz, vx, vy, vz, h: float, acc: AccelerationFn, k_start, k_mid,
               k_end) -> Tuple:
    """The stage arithmetic of one classical RK4 step of dp/dt = v, dv/dt = acc(v; k).

    The one RK4 of the project: :func:`rk4_step`, :func:`rk4_step_tuple` and paper 002's
    flying model (``pp_predict.physics.paper002``) are this with their own acceleration.
    Coordinates are plain floats or numpy arrays of one shape (one ball or many).

    Args:
        px, py, pz, vx, vy, vz: position [m] and velocity [m/s] at the start of the step.
        h: step [s].
        acc: ``acc(vx, vy, vz, k) -> (ax, ay, az)`` [m/s^2].
        k_start, k_mid, k_end: what ``acc`` reads besides the velocity (e.g. the spin and
            the ball's constants) at the start, the middle and the end of the step.

    Returns:
        (px, py, pz, vx, vy, vz) after the step.
    """
    h2 = 0.5 * h
    a1x, a1y, a1z = acc(vx, vy, vz, k_start)
    v2x, v2y, v2z = vx + h2 * a1x, vy + h2 * a1y, vz + h2 * a1z
    a2x, a2y, a2z = acc(v2x, v2y, v2z, k_mid)
    v3x, v3y, v3z = vx + h2 * a2x, vy + h2 * a2y, vz + h2 * a2z
    a3x, a3y, a3z = acc(v3x, v3y, v3z, k_mid)
    v4x, v4y, v4z = vx + h * a3x, vy + h * a3y, vz + h * a3z
    a4x, a4y, a4z = acc(v4x, v4y, v4z, k_end)
    c = h / 6.0
    return (px + c * (vx + 2.0 * v2x + 2.0 * v3x + v4x),
            py + c * (vy + 2.0 * v2y + 2.0 * v3y + v4y),
            pz + c * (vz + 2.0 * v2z + 2.0 * v3z + v4z),
            vx + c * (a1x + 2.0 * a2x + 2.0 * a3x + a4x),
            vy + c * (a1y + 2.0 * a2y + 2.0 * a3y + a4y),
            vz + c * (a1z + 2.0 * a2z + 2.0 * a3z + a4z))


# Scalar fast path used by the event-driven simulator (same equations, plain floats).

def _acc_f(vx: float, vy: float, vz: float,
           k: Tuple[float, float, float, float, float, float]) -> Tuple[float, float, float]:
    """The acceleration on floats; ``k`` = (wx, wy, wz, k_d, k_m, gravity)."""
    wx, wy, wz, kd, km, g = k
    s = kd * math.sqrt(vx * vx + vy * vy + vz * vz)
    return (-s * vx + km * (wy * vz - wz * vy),
            -s * vy + km * (wz * vx - wx * vz),
            -g - s * vz + km * (wx * vy - wy * vx))


def rk4_step_tuple(state: Tuple[float, ...], dt: float, ball: BallParams,
                   k_d: Optional[float] = None) -> Tuple[float, ...]:
    """:func:`rk4_step` for one ball on a flat 9-tuple (px, py, pz, vx, vy, vz, wx, wy, wz).

    About ten times faster than the numpy version for a single ball; used by
    :func:`pp_physics.simulate.simulate`. ``k_d`` [1/m] overrides the ball's drag constant
    (a filter that estimates it).
    """
    px, py, pz, vx, vy, vz, wx, wy, wz = state
    kd, km, g = (ball.k_d if k_d is None else k_d), ball.k_m, ball.gravity
    dh = math.exp(-ball.spin_decay * 0.5 * dt)
    hx, hy, hz = wx * dh, wy * dh, wz * dh
    ex, ey, ez = hx * dh, hy * dh, hz * dh
    return rk4_stages(px, py, pz, vx, vy, vz, dt, _acc_f, (wx, wy, wz, kd, km, g),
                      (hx, hy, hz, kd, km, g), (ex, ey, ez, kd, km, g)) + (ex, ey, ez)
