"""Impulsive contacts: ball-table rebound and ball-racket impact.

Table (Nakashima-type sliding/rolling impulse model, hollow sphere I = 2/3 m r^2)::

    v_z' = -e v_z                                   (v_z < 0 on impact)
    s    = (v_x - r w_y, v_y + r w_x, 0)            slip of the contact point v_t + w x (0,0,-r)
    J_n  = m (1 + e) |v_z|                          normal impulse
    rolling if  mu (1 + e) |v_z| >= (2/5) |s| :     dv_t = -(2/5) s   (slip ends, ball rolls)
    sliding otherwise:                              dv_t = -mu (1 + e) |v_z| s / |s|
    dw   = (m / I) (0, 0, -r) x dv_t = (3 / (2 r)) (dv_y, -dv_x, 0)

The 2/5 is 1 / (1 + m r^2 / I): a tangential impulse J changes the slip by
J/m + r^2 J / I = (5/2) J / m for the hollow sphere, so 2/5 of the slip is the change that
stops it. w_z is unchanged (no torque about the normal).

Racket (paper 003, Equation 2), racket orientation by the angles (alpha, beta) of paper 003::

    R = [[cos a cos b, -sin a, cos a sin b],
         [sin a cos b,  cos a, sin a sin b],
         [-sin b,       0,     cos b      ]]

The columns of R are the racket axes in the ``table`` frame; the first column is the face
normal n = (cos a cos b, sin a cos b, -sin b). alpha = beta = 0 is a face whose normal points
along +x (toward the opponent); alpha turns the normal about +z toward +y; beta > 0 tilts the
normal down (closes the face), beta < 0 tilts it up (opens the face). Paper 004 uses the names
the other way round (alpha = pitch about Y, beta = yaw about Z); this library follows 003.
"""

import math
from typing import Sequence, Tuple, Union

import numpy as np

from pp_physics.params import BallParams, RacketParams, TableParams

Vec = np.ndarray
Orientation = Union[np.ndarray, Sequence[float]]

_ROLLING_FRACTION = 0.4  # 1 / (1 + m r^2 / I) for I = 2/3 m r^2


def table_rebound(v: Vec, w: Vec, ball: BallParams = BallParams(),
                  table: TableParams = TableParams()) -> Tuple[Vec, Vec]:
    """Velocity and spin just after a bounce on the table (surface normal +z).

    Args:
        v: incoming velocity, (3,) or (N, 3) [m/s]; v_z must be <= 0.
        w: incoming spin, same shape [rad/s].
        ball: radius and inertia (hollow sphere).
        table: restitution e and friction mu.

    Returns:
        (v_out, w_out), same shapes as the inputs.
    """
    v_out, w_out, _ = table_rebound_details(v, w, ball, table)
    return v_out, w_out


def table_rebound_details(v: Vec, w: Vec, ball: BallParams = BallParams(),
                          table: TableParams = TableParams()
                          ) -> Tuple[Vec, Vec, Union[bool, np.ndarray]]:
    """:func:`table_rebound` plus whether the ball left rolling (True) or sliding (False)."""
    v = np.array(v, dtype=float)
    w = np.array(w, dtype=float)
    if v.shape[-1:] != (3,) or w.shape != v.shape:
        raise ValueError(f'v and w must both have shape (3,) or (N, 3), got {v.shape}, '
                         f'{w.shape}')
    if np.any(v[..., 2] > 0.0):
        raise ValueError('v[2] (vertical velocity) must be <= 0 at a table impact')
    r = ball.radius
    e = table.restitution
    vz_abs = -v[..., 2]
    slip_x = v[..., 0] - r * w[..., 1]
    slip_y = v[..., 1] + r * w[..., 0]
    slip = np.hypot(slip_x, slip_y)
    friction_dv = table.friction * (1.0 + e) * vz_abs
    rolling = friction_dv >= _ROLLING_FRACTION * slip
    with np.errstate(invalid='ignore', divide='ignore'):
        scale = np.where(rolling, _ROLLING_FRACTION,
                         friction_dv / np.where(slip > 0.0, slip, 1.0))
    dvx = -scale * slip_x
    dvy = -scale * slip_y
    gain = ball.mass * r / ball.inertia  # 3 / (2 r)
    v_out = v.copy()
    w_out = w.copy()
    v_out[..., 0] += dvx
    v_out[..., 1] += dvy
    v_out[..., 2] = e * vz_abs
    w_out[..., 0] += gain * dvy
    w_out[..., 1] -= gain * dvx
    return v_out, w_out, (bool(rolling) if np.ndim(rolling) == 0 else rolling)


def racket_frame(alpha: float, beta: float) -> np.ndarray:
    """Rotation matrix R of paper 003 (columns: racket normal, two in-face axes)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    return np.array([[ca * cb, -sa, ca * sb],
                     [sa * cb, ca, sa * sb],
                     [-sb, 0.0, cb]])


def racket_normal_from_angles(alpha: float, beta: float) -> np.ndarray:
    """Face normal (cos a cos b, sin a cos b, -sin b) for the angles of paper 003 [rad]."""
    return racket_frame(alpha, beta)[:, 0].copy()


def racket_angles_from_normal(normal: Vec) -> Tuple[float, float]:
    """Inverse of :func:`racket_normal_from_angles`: (alpha, beta) [rad] of a face normal.

    beta = -asin(n_z) in [-pi/2, pi/2], alpha = atan2(n_y, n_x) in (-pi, pi]; for a vertical
    normal alpha is 0. The normal need not be unit length.
    """
    n = np.asarray(normal, dtype=float)
    if n.shape != (3,):
        raise ValueError(f'normal must have shape (3,), got {n.shape}')
    norm = float(np.linalg.norm(n))
    if not norm > 0.0 or not math.isfinite(norm):
        raise ValueError('normal must be a finite non-zero vector')
    n = n / norm
    horizontal = math.hypot(n[0], n[1])
    beta = math.atan2(-n[2], horizontal)
    alpha = math.atan2(n[1], n[0]) if horizontal > 1e-12 else 0.0
    return alpha, beta


def _impact_matrix(racket: RacketParams, r: float, ke: float) -> np.ndarray:
    """The 6x6 block matrix [[A_vv, A_vw], [A_wv, A_ww]] of paper 003, Eq. 2, with the
    normal restitution ``ke`` (RacketParams.restitution at the impact's normal speed)."""
    kv, kw = racket.k_v, racket.k_w
    a = np.zeros((6, 6))
    a[0, 0] = -ke
    a[1, 1] = a[2, 2] = 1.0 - kv
    a[1, 5] = kv * r
    a[2, 4] = -kv * r
    a[4, 2] = -kw * r
    a[5, 1] = kw * r
    a[3, 3] = 1.0
    a[4, 4] = a[5, 5] = 1.0 - kw * r * r
    return a


def racket_rebound(v: Vec, w: Vec, orientation: Orientation, racket_velocity: Vec,
                   racket: RacketParams = RacketParams(),
                   ball: BallParams = BallParams()) -> Tuple[Vec, Vec]:
    """Velocity and spin just after a racket impact, paper 003 Equation 2.

    ``[R^T (v1 - V); R^T w1] = A [R^T (v0 - V); R^T w0]`` with R from the racket angles.

    Args:
        v: incoming ball velocity (3,) [m/s].
        w: incoming ball spin (3,) [rad/s].
        orientation: either the face normal (3 numbers, any length) or the angles
            (alpha, beta) [rad] of paper 003 (2 numbers); see the module docstring.
        racket_velocity: racket velocity V at the impact (3,) [m/s] (translation only).
        racket: k_e, k_v, k_w (k_e at the impact's normal speed, RacketParams.restitution).
        ball: its radius enters A_vw, A_wv, A_ww.

    The racket has two faces: if the ball moves away from the given normal's face, the
    opposite face (normal -n) is the one hit and is used instead.

    Raises:
        ValueError: for malformed inputs, or if the ball does not approach the racket at all
            (relative velocity along the normal is zero).
    """
    v0 = np.asarray(v, dtype=float)
    w0 = np.asarray(w, dtype=float)
    vr = np.asarray(racket_velocity, dtype=float)
    for name, arr in (('v', v0), ('w', w0), ('racket_velocity', vr)):
        if arr.shape != (3,):
            raise ValueError(f'{name} must have shape (3,), got {arr.shape}')
    orient = np.asarray(orientation, dtype=float)
    if orient.shape == (2,):
        alpha, beta = float(orient[0]), float(orient[1])
    elif orient.shape == (3,):
        alpha, beta = racket_angles_from_normal(orient)
    else:
        raise ValueError('orientation must be a normal (3,) or angles (alpha, beta), got shape '
                         f'{orient.shape}')
    rot = racket_frame(alpha, beta)
    rel = v0 - vr
    approach = float(rel @ rot[:, 0])
    if approach == 0.0:
        raise ValueError('ball does not approach the racket face (zero normal relative speed)')
    if approach > 0.0:
        # The other face is hit: turn the frame half a turn about its second axis.
        rot = rot @ np.diag([-1.0, 1.0, -1.0])
    state = np.concatenate([rot.T @ rel, rot.T @ w0])
    ke = racket.restitution(-float(state[0]))
    out = _impact_matrix(racket, ball.radius, ke) @ state
    v1 = vr + rot @ out[:3]
    w1 = rot @ out[3:]
    return v1, w1
