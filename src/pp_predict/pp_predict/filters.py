"""The extended Kalman filter of `physics/ekf`, and the small numerics the predictors share.

State ``x = (p, v, w)`` (9,): ball centre [m], velocity [m/s] and spin [rad/s] in the
``table`` frame, with the flight model of :mod:`pp_physics.flight`
(``dv/dt = g - k_d |v| v + k_m (w x v)``, ``dw/dt = 0``) at nominal k_d, k_m. Because only
k_m w shows in flight, the spin state is the spin that explains the curvature with the
nominal Magnus constant.

* **Start** from the first two observations: p = z2, v = the chord velocity moved to t2 by
  half a step of the model acceleration, with the covariance this implies (exact for the
  linearised model, no observation used twice); the spin from its prior (below).
* **Time update** over each observation interval: one RK4 step of the mean
  (:func:`pp_physics.flight.rk4_step_tuple`), ``P <- F P F^T + Q`` with F the second-order
  expansion ``I + A h + A^2 h^2 / 2`` of the model Jacobian A and Q a white-acceleration and
  spin random-walk noise. A step that comes down through z = r on the table is split at the
  contact (cubic Hermite root), the table rebound (:func:`pp_physics.contacts.table_rebound`,
  nominal e, mu) is applied to the mean, its finite-difference Jacobian to the covariance,
  and the spread of e and mu is added as noise.
* **Measurement update** with position observations whose noise is, by default,
  anisotropic like triangulated data: ``R = s_along^2 u u^T + s_across^2 (I - u u^T)`` with
  u the predicted flight direction. An observation may bring its own covariance (the fused
  state's ``position_covariance``); its eigenvalues are then floored at ``min_noise^2``
  (:meth:`BallEkf.measurement_noise`), so that an over-confident triangulation cannot make
  the filter brittle. The configured default is used as it is.
* **Spin prior**: in the frame of the initial horizontal flight direction d, topspin axis
  n = z x d and z: mean ``topspin_mean n``, standard deviations along d (spin about the flight
  direction, which barely shows in flight), n (top/backspin) and z (sidespin).
"""

import math
from dataclasses import dataclass, field, replace
from typing import List, Optional, Tuple

import numpy as np

from pp_physics.contacts import table_rebound
from pp_physics.flight import rk4_step_tuple
from pp_physics.params import BallParams, TableParams

#: (px, py, pz, vx, vy, vz, wx, wy, wz) [m, m/s, rad/s] with the spin in the ``table`` frame:
#: the EKF's state and what :func:`pp_physics.flight.rk4_step_tuple` integrates (paper 002's
#: predictor keeps its spin in the ball frame instead: ``physics.paper002.BallFrameState``)
TableState = Tuple[float, ...]


def _inv3(m: List[List[float]]) -> np.ndarray:
    """Inverse of a 3x3 matrix given as nested lists (cofactors; no LAPACK call)."""
    (a, b, c), (d, e, f), (g, h, i) = m
    ca, cb, cc = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * ca + b * cb + c * cc
    if det == 0.0:
        raise np.linalg.LinAlgError('singular innovation covariance')
    r = 1.0 / det
    return np.array([[ca * r, (c * h - b * i) * r, (b * f - c * e) * r],
                     [cb * r, (a * i - c * g) * r, (c * d - a * f) * r],
                     [cc * r, (b * g - a * h) * r, (a * e - b * d) * r]])


def hermite_root(c0: float, d0: float, c1: float, d1: float, h: float,
                 target: float) -> float:
    """Time in [0, h] where the cubic Hermite curve of a coordinate reaches ``target``.

    The coordinate goes from ``c0`` (rate ``d0``) to ``c1`` (rate ``d1``) over ``h`` and
    crosses ``target`` in between; Newton iterations from the linear guess.
    """
    den = c0 - c1
    s = 0.5 if den == 0.0 else min(1.0, max(0.0, (c0 - target) / den))
    hd0, hd1 = h * d0, h * d1
    for _ in range(8):
        s2 = s * s
        s3 = s2 * s
        f = ((2 * s3 - 3 * s2 + 1) * c0 + (s3 - 2 * s2 + s) * hd0
             + (-2 * s3 + 3 * s2) * c1 + (s3 - s2) * hd1 - target)
        df = ((6 * s2 - 6 * s) * c0 + (3 * s2 - 4 * s + 1) * hd0
              + (-6 * s2 + 6 * s) * c1 + (3 * s2 - 2 * s) * hd1)
        if df == 0.0:
            break
        s_new = min(1.0, max(0.0, s - f / df))
        if abs(s_new - s) < 1e-12:
            s = s_new
            break
        s = s_new
    return s * h


def on_table(x: float, y: float, table: TableParams) -> bool:
    """Whether (x, y) is on the playing surface (scalar fast path of pp_physics.geometry)."""
    return 0.0 <= x <= table.length and abs(y) <= table.half_width


def physical_rebound(state: TableState, ball: BallParams, table: TableParams) -> TableState:
    """State just after a table bounce by :func:`pp_physics.contacts.table_rebound`."""
    v = np.array(state[3:6])
    if v[2] > 0.0:
        v[2] = 0.0
    v_out, w_out = table_rebound(v, np.array(state[6:9]), ball, table)
    return tuple(state[0:3]) + tuple(v_out.tolist()) + tuple(w_out.tolist())


_I3 = np.eye(3)


def flight_jacobian_blocks(v: np.ndarray, w: np.ndarray, ball: BallParams
                           ) -> Tuple[np.ndarray, np.ndarray]:
    """(da/dv, da/dw) of a = g - k_d |v| v + k_m (w x v), each (3, 3)."""
    vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
    wx, wy, wz = float(w[0]), float(w[1]), float(w[2])
    kd, km = ball.k_d, ball.k_m
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    a = kd * speed
    b = kd / speed if speed > 0.0 else 0.0
    # -k_d (|v| I + v v^T / |v|) + k_m [w]x  and  -k_m [v]x
    av = np.array([[-a - b * vx * vx, -b * vx * vy - km * wz, -b * vx * vz + km * wy],
                   [-b * vy * vx + km * wz, -a - b * vy * vy, -b * vy * vz - km * wx],
                   [-b * vz * vx - km * wy, -b * vz * vy + km * wx, -a - b * vz * vz]])
    aw = np.array([[0.0, km * vz, -km * vy],
                   [-km * vz, 0.0, km * vx],
                   [km * vy, -km * vx, 0.0]])
    return av, aw


_I9 = np.eye(9)
_Q_PP, _Q_PV, _Q_VV, _Q_WW = (np.zeros((9, 9)) for _ in range(4))
_Q_PP[0:3, 0:3] = _I3
_Q_PV[0:3, 3:6] = _Q_PV[3:6, 0:3] = _I3
_Q_VV[3:6, 3:6] = _I3
_Q_WW[6:9, 6:9] = _I3


def transition_matrix(v: np.ndarray, w: np.ndarray, h: float, ball: BallParams
                      ) -> np.ndarray:
    """F = I + A h + A^2 h^2 / 2 (+ A^3 h^3 / 6 for h > 15 ms) of the 9-state model over h.

    A is the Jacobian of (v, g - k_d |v| v + k_m (w x v), -spin_decay w) at (v, w).
    """
    av, aw = flight_jacobian_blocks(v, w, ball)
    a = np.zeros((9, 9))
    a[0:3, 3:6] = _I3
    a[3:6, 3:6] = av
    a[3:6, 6:9] = aw
    if ball.spin_decay > 0.0:
        a[6:9, 6:9] = -ball.spin_decay * _I3
    a2 = a @ a
    f = _I9 + h * a + (0.5 * h * h) * a2
    if h > 0.015:
        f += (h * h * h / 6.0) * (a2 @ a)
    return f


def rebound_jacobian(state: TableState, ball: BallParams, table: TableParams,
                     restitution_sd: float, friction_sd: float
                     ) -> Tuple[TableState, np.ndarray, np.ndarray]:
    """(state after, G (9, 9), Q (9, 9)): rebound, its Jacobian, the noise from e and mu.

    Finite differences of :func:`pp_physics.contacts.table_rebound` (one batched call for
    the velocity and spin columns); Q = J_e J_e^T sd_e^2 + J_mu J_mu^T sd_mu^2.
    """
    v0 = np.array(state[3:6], dtype=float)
    w0 = np.array(state[6:9], dtype=float)
    v0[2] = min(v0[2], 0.0)
    steps = np.array([1e-4, 1e-4, -1e-4, 1e-2, 1e-2, 1e-2])    # v_z perturbed downward
    vb = np.repeat(v0[None, :], 7, axis=0)
    wb = np.repeat(w0[None, :], 7, axis=0)
    vb[1:4] += np.diag(steps[0:3])
    wb[4:7] += np.diag(steps[3:6])
    v_out, w_out = table_rebound(vb, wb, ball, table)
    base = np.concatenate([v_out[0], w_out[0]])
    g = np.eye(9)
    g[3:9, 3:9] = (np.concatenate([v_out[1:], w_out[1:]], axis=1) - base).T / steps
    after = tuple(state[0:3]) + tuple(base.tolist())
    q = np.zeros((9, 9))
    for name, sd, upper in (('restitution', restitution_sd, 1.0),
                            ('friction', friction_sd, 10.0)):
        if sd <= 0.0:
            continue
        value = getattr(table, name)
        step = 1e-3 if value + 1e-3 <= upper else -1e-3
        vp, wp = table_rebound(v0, w0, ball, replace(table, **{name: value + step}))
        j = np.zeros(9)
        j[3:9] = (np.concatenate([vp, wp]) - base) / step
        q += np.outer(j, j) * (sd * sd)
    return after, g, q


#: relative tolerance of :func:`covariance_problem` (of the largest entry's magnitude)
COVARIANCE_TOLERANCE = 1e-6


def covariance_problems(cov: np.ndarray, tolerance: float = COVARIANCE_TOLERANCE
                        ) -> Optional[Tuple[int, str]]:
    """The first of a stack (M, 3, 3) of position covariances [m^2] that cannot be a
    measurement noise, as (index, short phrase naming the problem), or None if all can.

    Each must be finite, symmetric and positive semi-definite (every principal minor >= 0),
    within ``tolerance`` relative to the block's largest entry (to its power for the
    minors). Vectorized: cheap enough for every call of a predictor.
    """
    c = np.asarray(cov, dtype=float)
    if c.ndim != 3 or c.shape[1:] != (3, 3):
        return 0, f'not 3 x 3 (shape {c.shape})'
    finite = np.isfinite(c).all(axis=(1, 2))
    c = np.where(finite[:, None, None], c, 0.0)
    s = np.abs(c).max(axis=(1, 2))
    tol = tolerance * s
    asym = np.abs(c - np.transpose(c, (0, 2, 1))).max(axis=(1, 2))
    symmetric = asym <= tol
    m = 0.5 * (c + np.transpose(c, (0, 2, 1)))
    a, b, d = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    xy, xz, yz = m[:, 0, 1], m[:, 0, 2], m[:, 1, 2]
    minors2 = np.stack([a * b - xy * xy, a * d - xz * xz, b * d - yz * yz], axis=1)
    det = a * minors2[:, 2] - xy * (xy * d - yz * xz) + xz * (xy * yz - b * xz)
    psd = ((np.stack([a, b, d], axis=1) >= -tol[:, None]).all(axis=1)
           & (minors2 >= -(tol * s)[:, None]).all(axis=1) & (det >= -tol * s * s))
    ok = finite & symmetric & psd
    if ok.all():
        return None
    i = int(np.argmin(ok))
    if not finite[i]:
        return i, 'not finite'
    if not symmetric[i]:
        return i, f'not symmetric (largest |c_ij - c_ji| = {asym[i]:.3g} m^2)'
    low = float(np.linalg.eigvalsh(m[i])[0])
    return i, f'not positive semi-definite (smallest eigenvalue {low:.3g} m^2)'


def covariance_problem(cov: np.ndarray, tolerance: float = COVARIANCE_TOLERANCE
                       ) -> Optional[str]:
    """What is wrong with one (3, 3) position covariance [m^2] as a measurement noise (a
    short phrase), or None: see :func:`covariance_problems`."""
    c = np.asarray(cov, dtype=float)
    if c.shape != (3, 3):
        return f'not 3 x 3 (shape {c.shape})'
    found = covariance_problems(c[None], tolerance)
    return None if found is None else found[1]


def floor_covariance(cov: np.ndarray, min_sd: float) -> np.ndarray:
    """``cov`` (3, 3) or a stack (..., 3, 3) [m^2] with each block's eigenvalues raised to
    at least ``min_sd^2`` (one batched eigen-decomposition).

    A block with no eigenvalue below the floor keeps its values exactly.
    """
    c = np.asarray(cov, dtype=float)
    floor = min_sd * min_sd
    vals, vecs = np.linalg.eigh(0.5 * (c + np.swapaxes(c, -1, -2)))
    low = vals[..., 0] < floor
    if not np.any(low):
        return c
    out = np.array(c)
    v = vecs[low]
    out[low] = (v * np.maximum(vals[low], floor)[..., None, :]) @ np.swapaxes(v, -1, -2)
    return out


@dataclass(frozen=True)
class EkfConfig:
    """Noise, prior and contact settings of :class:`BallEkf` (SI units)."""

    noise_along: float = 0.003          #: observation noise along the flight [m] RMS
    noise_across: float = 0.001         #: observation noise across the flight [m] RMS
    accel_noise: float = 0.002          #: white-acceleration density q_a [m^2/s^3]
    spin_noise: float = 0.0             #: spin random-walk density [rad^2/s^3]
    topspin_mean: float = 30.0          #: prior mean along the topspin axis z x d [rad/s]
    topspin_sd: float = 220.0           #: prior sd along the topspin axis [rad/s]
    sidespin_sd: float = 120.0          #: prior sd about z [rad/s]
    along_sd: float = 60.0              #: prior sd about the flight direction d [rad/s]
    restitution_sd: float = 0.017       #: spread of e added at a bounce in the filter [-]
    friction_sd: float = 0.058          #: spread of mu added at a bounce in the filter [-]
    #: least observation noise [m] RMS in any direction for a covariance that comes with an
    #: observation (not applied to noise_along / noise_across)
    min_noise: float = 0.0005
    ball: BallParams = field(default_factory=BallParams)
    #: contact model: nominal friction, restitution at the real-play median 0.93
    table: TableParams = field(default_factory=lambda: TableParams(restitution=0.93))

    def __post_init__(self) -> None:
        for name in ('noise_along', 'noise_across'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'EkfConfig.{name} must be > 0, got {getattr(self, name)!r}')
        for name in ('accel_noise', 'spin_noise', 'topspin_sd', 'sidespin_sd', 'along_sd',
                     'restitution_sd', 'friction_sd', 'min_noise'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'EkfConfig.{name} must be finite and >= 0, got {value!r}')


@dataclass
class FilterBounce:
    """A table contact the filter went through: time, state just before and just after."""

    t: float
    before: TableState
    after: TableState


class BallEkf:
    """The 9-state EKF over one flight; feed observations in time order with :meth:`add`."""

    def __init__(self, config: EkfConfig = EkfConfig()):
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget the flight."""
        self.t: Optional[float] = None
        self.x = np.zeros(9)
        self.P = np.eye(9)
        self.n = 0
        self.bounces: List[FilterBounce] = []
        self._first: Optional[Tuple[float, np.ndarray, Optional[np.ndarray]]] = None

    @property
    def started(self) -> bool:
        """Whether the filter has a state (two observations or more)."""
        return self.n >= 2

    def _noise(self, u: np.ndarray) -> np.ndarray:
        c = self.config
        ux, uy, uz = float(u[0]), float(u[1]), float(u[2])
        norm2 = ux * ux + uy * uy + uz * uz
        across = c.noise_across ** 2
        if norm2 <= 0.0:
            return _I3 * across
        d = (c.noise_along ** 2 - across) / norm2
        return np.array([[across + d * ux * ux, d * ux * uy, d * ux * uz],
                         [d * uy * ux, across + d * uy * uy, d * uy * uz],
                         [d * uz * ux, d * uz * uy, across + d * uz * uz]])

    def measurement_noise(self, covariances: np.ndarray) -> np.ndarray:
        """Observation covariances (3, 3) or (..., 3, 3) [m^2] as the filter takes them:
        eigenvalues floored at ``min_noise^2`` (:func:`floor_covariance`, batched)."""
        return floor_covariance(covariances, self.config.min_noise)

    def spin_prior(self, v: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """(mean (3,), covariance (3, 3)) of the spin for a flight with velocity ``v``."""
        c = self.config
        d = np.array([v[0], v[1], 0.0])
        norm = float(np.linalg.norm(d))
        d = d / norm if norm > 0.0 else np.array([-1.0, 0.0, 0.0])
        z = np.array([0.0, 0.0, 1.0])
        n = np.cross(z, d)
        cov = (c.along_sd ** 2 * np.outer(d, d) + c.topspin_sd ** 2 * np.outer(n, n)
               + c.sidespin_sd ** 2 * np.outer(z, z))
        return c.topspin_mean * n, cov

    def add(self, t: float, z: np.ndarray, covariance: Optional[np.ndarray] = None) -> None:
        """Take one observation (time [s], position (3,) [m]); times must increase.

        ``covariance`` (3, 3) [m^2]: the observation's noise R, used as given: check it
        (:func:`covariance_problem`) and floor it (:meth:`measurement_noise`) first; None:
        the configured default.
        """
        z = np.asarray(z, dtype=float)
        r = covariance
        if self.n == 0:
            self._first = (float(t), z.copy(), r)
            self.t = float(t)
            self.n = 1
            return
        if self.n == 1:
            self._start(float(t), z, r)
            return
        self._propagate(float(t) - self.t)
        self.t = float(t)
        self._update(z, r)
        self.n += 1

    def _start(self, t2: float, z2: np.ndarray, r2: Optional[np.ndarray]) -> None:
        c = self.config
        t1, z1, r1 = self._first
        dt = t2 - t1
        chord = (z2 - z1) / dt
        w_mean, w_cov = self.spin_prior(chord)
        acc = np.array(rk4_step_tuple(tuple(z2) + tuple(chord) + tuple(w_mean), 0.5 * dt,
                                      c.ball)[3:6]) - chord
        if r1 is None or r2 is None:
            r = self._noise(chord)
            r1 = r if r1 is None else r1
            r2 = r if r2 is None else r2
        _, aw = flight_jacobian_blocks(chord, w_mean, c.ball)
        half = 0.5 * dt
        p = np.zeros((9, 9))
        p[0:3, 0:3] = r2
        p[0:3, 3:6] = r2 / dt
        p[3:6, 0:3] = r2 / dt
        p[3:6, 3:6] = (r1 + r2) / dt ** 2 + half ** 2 * aw @ w_cov @ aw.T
        p[3:6, 6:9] = half * aw @ w_cov
        p[6:9, 3:6] = p[3:6, 6:9].T
        p[6:9, 6:9] = w_cov
        self.x = np.concatenate([z2, chord + acc, w_mean])
        self.P = p
        self.t = t2
        self.n = 2

    def _process_noise(self, h: float) -> Optional[np.ndarray]:
        c = self.config
        qa, qw = c.accel_noise, c.spin_noise
        if qa <= 0.0 and qw <= 0.0:
            return None
        # white acceleration (density qa) and spin random walk (density qw) over h
        return ((qa * h ** 3 / 3.0) * _Q_PP + (qa * h * h / 2.0) * _Q_PV
                + (qa * h) * _Q_VV + (qw * h) * _Q_WW)

    def _covariance_step(self, x: np.ndarray, h: float) -> None:
        f = transition_matrix(x[3:6], x[6:9], h, self.config.ball)
        q = self._process_noise(h)
        self.P = f @ self.P @ f.T if q is None else f @ self.P @ f.T + q

    def _propagate(self, h: float) -> None:
        c = self.config
        ball, table = c.ball, c.table
        s0 = tuple(self.x.tolist())
        s1 = rk4_step_tuple(s0, h, ball)
        r = ball.radius
        if s0[2] >= r > s1[2]:
            tau = hermite_root(s0[2], s0[5], s1[2], s1[5], h, r)
            sc = rk4_step_tuple(s0, tau, ball) if tau > 0.0 else s0
            if sc[5] < 0.0 and on_table(sc[0], sc[1], table):
                self._covariance_step(self.x, tau)
                after, g, qb = rebound_jacobian(sc, ball, table, c.restitution_sd,
                                                c.friction_sd)
                self.P = g @ self.P @ g.T + qb
                self.bounces.append(FilterBounce(self.t + tau, sc, after))
                rest = h - tau
                xa = np.array(after)
                if rest > 0.0:
                    self._covariance_step(xa, rest)
                    xa = np.array(rk4_step_tuple(after, rest, ball))
                self.x = xa
                return
        self._covariance_step(self.x, h)
        self.x = np.array(s1)

    def _update(self, z: np.ndarray, r: Optional[np.ndarray]) -> None:
        if r is None:
            r = self._noise(self.x[3:6])
        p = self.P
        k = p[:, 0:3] @ _inv3((p[0:3, 0:3] + r).tolist())
        self.x = self.x + k @ (z - self.x[0:3])
        p = p - k @ p[0:3, :]
        self.P = 0.5 * (p + p.T)
