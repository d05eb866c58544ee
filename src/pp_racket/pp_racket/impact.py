"""Paper 003's impact model (Eq. 2) solved for the racket: the face normal, and the racket
speed where the robot may choose it.

Eq. 2 (:func:`pp_physics.contacts.racket_rebound`) with u0 = v0 - V the ball's velocity
relative to the racket, u_n = u0 . n its normal part, r the ball radius, reads (see
pp_physics.params.RacketParams)::

    v1 - V = (1 - k_v) u0 - (1 + k_e - k_v) u_n n + k_v r (w0 x n)

Every term but the second is known once the desired v1 and the racket velocity V are, so
with a = v1 - V - (1 - k_v) u0 and b = k_v r the equation is a - b (w0 x n) = lam n with
lam = -(1 + k_e - k_v) u_n: the tangential part (two equations) fixes the direction of n,
the normal part (one equation) the scale lam. The direction has a closed form: the linear
system (lam I + b [w0]x) n = a has the inverse (lam^2 I - lam b [w0]x + b^2 w0 w0^T) /
(lam (lam^2 + b^2 |w0|^2)), and |n| = 1 becomes a quadratic in mu = lam^2,

    mu^2 + (b^2 |w0|^2 - |a|^2) mu - b^2 (w0 . a)^2 = 0,

whose positive root gives n for lam = +sqrt(mu) (the face toward the ball). No iteration.

* Free speed (:func:`invert_free`, V = s n, the racket moving along its normal): V drops
  out of the tangential part (u0_t = v0_t), so n is the closed form with
  a = v1 - (1 - k_v) v0, and the normal part gives s = (v1 . n + k_e v0 . n) / (1 + k_e)
  (:func:`free_speed`: a quadratic where k_e depends on the normal impact speed,
  RacketParams.k_e_slope): three equations, three unknowns (alpha, beta, s), solved
  exactly. Everywhere here k_e is RacketParams.restitution at the impact's normal speed.
* Fixed speed (:func:`invert_fixed`, V given): the direction is again exact, and what is
  left is the one scalar equation lam = -(1 + k_e - k_v) u_n, generally not met for an
  arbitrary v1: its mismatch :attr:`FixedImpact.mismatch` [m/s] is what the physics
  planner drives to zero by choosing the flight time (papers.md "Fixed speed [OURS]";
  paper 004 lets its flight duration float the same way).

The incoming spin (:func:`incoming_spin`) is the request's ``ball_spin`` when given, else
zero; on request it is estimated from ``ball_acceleration_z`` instead (see there).
"""

import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from pp_physics.contacts import racket_rebound
from pp_physics.params import BallParams, RacketParams, RESTITUTION_REFERENCE_SPEED
from pp_racket.base import NoSolution, StrikeRequest, vec3

#: Below this |v_x| [m/s] the vertical acceleration says nothing about the spin.
_MIN_VX_FOR_SPIN = 1.0


@dataclass(frozen=True)
class FreeImpact:
    """Free-speed solution: face ``normal`` and racket speed ``speed`` along it [m/s]."""

    normal: np.ndarray
    speed: float

    @property
    def racket_velocity(self) -> np.ndarray:
        """V = s n [m/s]."""
        return self.speed * self.normal


@dataclass(frozen=True)
class FixedImpact:
    """Fixed-speed solution: the face ``normal`` whose tangential equations hold exactly,
    and ``mismatch`` = lam + (1 + k_e - k_v) u_n [m/s], zero when v1 is producible
    (positive: v1 asks for more normal speed than the racket gives)."""

    normal: np.ndarray
    mismatch: float


def face_direction(a, w0, b: float) -> Tuple[np.ndarray, float]:
    """The unit n and lam > 0 with a - b (w0 x n) = lam n (closed form, module docstring).

    Raises:
        NoSolution: when a vanishes (no velocity change to make).
    """
    nx, ny, nz, lam = face_direction_floats(*(float(c) for c in a),
                                            *(float(c) for c in w0), b)
    return np.array([nx, ny, nz]), lam


def face_direction_floats(ax: float, ay: float, az: float, wx: float, wy: float, wz: float,
                          b: float) -> Tuple[float, float, float, float]:
    """:func:`face_direction` in plain floats: (n_x, n_y, n_z, lam)."""
    aa = ax * ax + ay * ay + az * az
    bw2 = b * b * (wx * wx + wy * wy + wz * wz)
    wa = wx * ax + wy * ay + wz * az
    lin = aa - bw2
    mu = 0.5 * (lin + math.sqrt(lin * lin + 4.0 * b * b * wa * wa))
    if not mu > 1e-18:
        raise NoSolution('impact inversion: the face normal is undetermined (no velocity '
                         'change to make)')
    lam = math.sqrt(mu)
    lb, bbw = lam * b, b * b * wa
    nx = mu * ax - lb * (wy * az - wz * ay) + bbw * wx
    ny = mu * ay - lb * (wz * ax - wx * az) + bbw * wy
    nz = mu * az - lb * (wx * ay - wy * ax) + bbw * wz
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    return nx / norm, ny / norm, nz / norm, lam


def face_directions(a, w0, b: float) -> Tuple[np.ndarray, np.ndarray]:
    """:func:`face_direction` for each row of ``a`` (N, 3) at once: (n (N, 3), lam (N,))."""
    a = np.asarray(a, dtype=float)
    w0 = np.asarray(w0, dtype=float)
    aa = np.sum(a * a, axis=1)
    bw2 = b * b * float(w0 @ w0)
    wa = a @ w0
    lin = aa - bw2
    mu = 0.5 * (lin + np.sqrt(lin * lin + 4.0 * b * b * wa * wa))
    if not np.all(mu > 1e-18):
        raise NoSolution('impact inversion: the face normal is undetermined (no velocity '
                         'change to make)')
    lam = np.sqrt(mu)
    n = (mu[:, None] * a - (lam * b)[:, None] * np.cross(w0, a)
         + (b * b * wa)[:, None] * w0)
    return n / np.linalg.norm(n, axis=1, keepdims=True), lam


def invert_free(v0, w0, v1, racket: RacketParams = RacketParams(),
                ball: BallParams = BallParams()) -> FreeImpact:
    """Normal n and speed s of a racket moving along its normal (V = s n) that turns the
    ball (v0, w0) into v1 under Eq. 2.

    Raises:
        NoSolution: if the solution would not have the ball approach the face.
    """
    v0, w0, v1 = vec3('v0', v0), vec3('w0', w0), vec3('v1', v1)
    kv = racket.k_v
    n, _ = face_direction(v1 - (1.0 - kv) * v0, w0, kv * ball.radius)
    v0n = float(v0 @ n)
    return FreeImpact(normal=n, speed=free_speed(v0n, float(v1 @ n), racket))


def free_speed(v0n: float, v1n: float, racket: RacketParams = RacketParams()) -> float:
    """The speed s [m/s] of a racket moving along its normal that turns the normal velocity
    v0n of the ball into v1n, with k_e(q) of the normal impact speed q = s - v0n
    (RacketParams.restitution): v1n - s = k_e(q) q, a quadratic in q; for a constant k_e
    s = (v1n + k_e v0n) / (1 + k_e).

    Raises:
        NoSolution: if no s has the ball approach the face (q > 0).
    """
    k1 = racket.k_e_slope
    bq = 1.0 + racket.k_e - k1 * RESTITUTION_REFERENCE_SPEED
    d = v1n - v0n
    disc = bq * bq + 4.0 * k1 * d
    if not disc >= 0.0:
        raise NoSolution('impact inversion: no racket speed gives this normal velocity')
    root = bq + math.sqrt(disc)
    q = 2.0 * d / root if root != 0.0 else math.nan
    if not q > 0.0:
        raise NoSolution('impact inversion: the ball would not approach the racket face')
    return v0n + q


def invert_fixed(v0, w0, v1, racket_velocity, racket: RacketParams = RacketParams(),
                 ball: BallParams = BallParams()) -> FixedImpact:
    """Normal n for the racket velocity V such that the tangential part of Eq. 2 gives
    v1 exactly, with the mismatch of its normal part (:class:`FixedImpact`)."""
    v0, w0, v1 = vec3('v0', v0), vec3('w0', w0), vec3('v1', v1)
    vr = vec3('racket_velocity', racket_velocity)
    kv = racket.k_v
    u0 = v0 - vr
    n, lam = face_direction(v1 - vr - (1.0 - kv) * u0, w0, kv * ball.radius)
    un = float(u0 @ n)
    return FixedImpact(normal=n, mismatch=lam + (1.0 + racket.restitution(-un) - kv) * un)


def fixed_mismatch(v0, w0, v1s, racket_velocity, racket: RacketParams = RacketParams(),
                   ball: BallParams = BallParams()) -> np.ndarray:
    """:attr:`FixedImpact.mismatch` for each row of ``v1s`` (N, 3) at once [m/s]."""
    v0, w0 = vec3('v0', v0), vec3('w0', w0)
    vr = vec3('racket_velocity', racket_velocity)
    v1s = np.asarray(v1s, dtype=float)
    kv = racket.k_v
    u0 = v0 - vr
    n, lam = face_directions(v1s - vr - (1.0 - kv) * u0, w0, kv * ball.radius)
    un = n @ u0
    return lam + (1.0 + racket.restitution(-un) - kv) * un


def spin_after(v0, w0, normal, racket_velocity, racket: RacketParams = RacketParams(),
               ball: BallParams = BallParams()) -> np.ndarray:
    """The outgoing spin of Eq. 2, w1 = w0 + k_w r (n x s) with the slip
    s = u0_t - r (w0 x n) (pp_physics.params.RacketParams): the spin part of
    :func:`pp_physics.contacts.racket_rebound` for a unit ``normal`` facing the ball, in
    plain floats (the planners' solves call it once per flight they integrate)."""
    nx, ny, nz = (float(c) for c in normal)
    wx, wy, wz = (float(c) for c in w0)
    ux, uy, uz = (float(v0[i]) - float(racket_velocity[i]) for i in range(3))
    r = ball.radius
    un = ux * nx + uy * ny + uz * nz
    sx = ux - un * nx - r * (wy * nz - wz * ny)
    sy = uy - un * ny - r * (wz * nx - wx * nz)
    sz = uz - un * nz - r * (wx * ny - wy * nx)
    g = racket.k_w * r
    return np.array([wx + g * (ny * sz - nz * sy), wy + g * (nz * sx - nx * sz),
                     wz + g * (nx * sy - ny * sx)])


def rebound_residual(v0, w0, v1, normal, racket_velocity,
                     racket: RacketParams = RacketParams(),
                     ball: BallParams = BallParams()) -> float:
    """|racket_rebound(...) - v1| [m/s]: how well a racket state produces v1 under Eq. 2."""
    out, _ = racket_rebound(np.asarray(v0, dtype=float), np.asarray(w0, dtype=float), normal,
                            np.asarray(racket_velocity, dtype=float), racket, ball)
    return float(np.linalg.norm(out - np.asarray(v1, dtype=float)))


def spin_from_vertical_acceleration(v0, acceleration_z: float,
                                    ball: BallParams = BallParams()) -> np.ndarray:
    """The spin (0, w_y, 0) [rad/s] that explains a vertical acceleration [m/s^2] under the
    nominal flight model: a_z = -g - k_d |v| v_z + k_m (w x v)_z, (w x v)_z = -w_y v_x.

    Only the spin about the y axis (top/backspin of a ball moving along x) changes a_z,
    so this is all a_z can tell (paper 004's reason for using a_iz); zero when |v_x| is
    below 1 m/s. It amplifies errors: 1 m/s^2 of a_z is 90 rad/s at v_x = 5 m/s.
    """
    v0 = vec3('v0', v0)
    if not math.isfinite(acceleration_z):
        raise ValueError(f'acceleration_z must be finite, got {acceleration_z!r}')
    if abs(v0[0]) < _MIN_VX_FOR_SPIN or ball.k_m == 0.0:
        return np.zeros(3)
    speed = float(np.linalg.norm(v0))
    magnus_z = acceleration_z + ball.gravity + ball.k_d * speed * v0[2]
    return np.array([0.0, -magnus_z / (ball.k_m * v0[0]), 0.0])


def incoming_spin(request: StrikeRequest, ball: BallParams = BallParams(),
                  from_acceleration: bool = False) -> np.ndarray:
    """The incoming spin w0 [rad/s] the planner assumes for ``request``.

    ``request.ball_spin`` when given (the truth, or a predictor's estimate); else, with
    ``from_acceleration``, :func:`spin_from_vertical_acceleration` of
    ``request.ball_acceleration_z``; else zero. The estimate is off by default because
    StrikeRequest's default a_z (-9.81, gravity alone) would read as spin.
    """
    if request.ball_spin is not None:
        return np.array(request.ball_spin, dtype=float)
    if from_acceleration:
        return spin_from_vertical_acceleration(request.ball_velocity,
                                               request.ball_acceleration_z, ball)
    return np.zeros(3)
