"""The extended Kalman filter of `physics/ekf`, and the small numerics the predictors share.

State ``x = (p, v, w, k_d)`` (10,): ball centre [m], velocity [m/s] and spin [rad/s] in the
``table`` frame and the drag constant [1/m], with the flight model of :mod:`pp_physics.flight`
(``dv/dt = g - k_d |v| v + k_m (w x v)``, ``dw/dt = 0``, ``dk_d/dt = 0``) at the nominal
k_m. Because only k_m w shows in flight, the spin state is the spin that explains the
curvature with the nominal Magnus constant. The drag starts at the ball's (the prior mean)
with the prior sd ``drag_sd`` (in units of C_D; 0 keeps it fixed): real balls differ in drag
far more than any spin-free model assumes (C_D 0.30-0.53 fitted on real flights, see
docs/SIM.md), and 30 observations resolve it.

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
from pp_predict.measurement import floor_covariance

_LOG_2PI = math.log(2.0 * math.pi)

#: (px, py, pz, vx, vy, vz, wx, wy, wz) [m, m/s, rad/s] with the spin in the ``table`` frame:
#: the EKF's state and what :func:`pp_physics.flight.rk4_step_tuple` integrates (paper 002's
#: predictor keeps its spin in the ball frame instead: ``physics.paper002.BallFrameState``)
TableState = Tuple[float, ...]


def _det3(m: List[List[float]]) -> float:
    """Determinant of a 3x3 matrix given as nested lists."""
    (a, b, c), (d, e, f), (g, h, i) = m
    return a * (e * i - f * h) + b * (f * g - d * i) + c * (d * h - e * g)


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


def flight_jacobian_blocks(v: np.ndarray, w: np.ndarray, ball: BallParams,
                           k_d: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray]:
    """(da/dv, da/dw) of a = g - k_d |v| v + k_m (w x v), each (3, 3); ``k_d`` [1/m]
    overrides the ball's."""
    vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
    wx, wy, wz = float(w[0]), float(w[1]), float(w[2])
    kd, km = (ball.k_d if k_d is None else k_d), ball.k_m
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


#: the filter's state: p, v, w (as TableState) and the drag constant k_d [1/m]
STATE_SIZE = 10
_I_STATE = np.eye(STATE_SIZE)
_Q_PP, _Q_PV, _Q_VV, _Q_WW = (np.zeros((STATE_SIZE, STATE_SIZE)) for _ in range(4))
_Q_PP[0:3, 0:3] = _I3
_Q_PV[0:3, 3:6] = _Q_PV[3:6, 0:3] = _I3
_Q_VV[3:6, 3:6] = _I3
_Q_WW[6:9, 6:9] = _I3


def transition_matrix(v: np.ndarray, w: np.ndarray, h: float, ball: BallParams,
                      k_d: Optional[float] = None) -> np.ndarray:
    """F = I + A h + A^2 h^2 / 2 (+ A^3 h^3 / 6 for h > 15 ms) of the 10-state model
    (p, v, w, k_d) over h.

    A is the Jacobian of (v, g - k_d |v| v + k_m (w x v), 0, 0) at (v, w, k_d); ``k_d``
    [1/m] overrides the ball's.
    """
    av, aw = flight_jacobian_blocks(v, w, ball, k_d)
    a = np.zeros((STATE_SIZE, STATE_SIZE))
    a[0:3, 3:6] = _I3
    a[3:6, 3:6] = av
    a[3:6, 6:9] = aw
    speed = math.sqrt(float(v[0]) ** 2 + float(v[1]) ** 2 + float(v[2]) ** 2)
    a[3:6, 9] = -speed * np.asarray(v[0:3], dtype=float)
    if ball.spin_decay > 0.0:
        a[6:9, 6:9] = -ball.spin_decay * _I3
    a2 = a @ a
    f = _I_STATE + h * a + (0.5 * h * h) * a2
    if h > 0.015:
        f += (h * h * h / 6.0) * (a2 @ a)
    return f


def rebound_jacobian(state: TableState, ball: BallParams, table: TableParams,
                     restitution_sd: float, friction_sd: float
                     ) -> Tuple[TableState, np.ndarray, np.ndarray]:
    """(state after, G, Q (10, 10)): rebound, its Jacobian, the noise from e and mu.

    ``state`` is a TableState (9) or the filter's state (10, with k_d, which the bounce
    keeps); the state after has the same length.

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
    g = np.eye(STATE_SIZE)
    g[3:9, 3:9] = (np.concatenate([v_out[1:], w_out[1:]], axis=1) - base).T / steps
    after = tuple(state[0:3]) + tuple(base.tolist()) + tuple(state[9:])
    q = np.zeros((STATE_SIZE, STATE_SIZE))
    for name, sd, upper in (('restitution', restitution_sd, 1.0),
                            ('friction', friction_sd, 10.0)):
        if sd <= 0.0:
            continue
        value = getattr(table, name)
        step = 1e-3 if value + 1e-3 <= upper else -1e-3
        vp, wp = table_rebound(v0, w0, ball, replace(table, **{name: value + step}))
        j = np.zeros(STATE_SIZE)
        j[3:9] = (np.concatenate([vp, wp]) - base) / step
        q += np.outer(j, j) * (sd * sd)
    return after, g, q


@dataclass(frozen=True)
class EkfConfig:
    """Noise, prior and contact settings of :class:`BallEkf` (SI units)."""

    #: observation noise along the flight [m] RMS: the residual of the flight-model fits to
    #: the real development flights (``pp sim calibrate-real``; the simulator's default too)
    noise_along: float = 0.0022
    noise_across: float = 0.0011        #: observation noise across the flight [m] RMS (idem)
    #: white-acceleration density q_a [m^2/s^3]: the model error of the flight (real balls
    #: and the out-of-model truth are not the filter's model); 0.01 chosen on the real
    #: development set with validation seed 1500 (0.002 before: real 40.7 -> 39.1 mm at 30
    #: observations, 95 % coverage 83-97 % -> 96-99 %; validation 16.1 -> 16.4 mm)
    accel_noise: float = 0.01
    spin_noise: float = 0.0             #: spin random-walk density [rad^2/s^3]
    topspin_mean: float = 30.0          #: prior mean along the topspin axis z x d [rad/s]
    topspin_sd: float = 220.0           #: prior sd along the topspin axis [rad/s]
    sidespin_sd: float = 120.0          #: prior sd about z [rad/s]
    sidespin_mean: float = 0.0          #: prior mean about z [rad/s] (a spin class's)
    along_sd: float = 60.0              #: prior sd about the flight direction d [rad/s]
    #: spread of e added at a bounce in the filter [-]: the sd of the calibrated simulator's
    #: U(0.89, 0.99) (the real bounces: 0.91 without spin, 0.97-0.99 with it)
    restitution_sd: float = 0.029
    friction_sd: float = 0.058          #: spread of mu added at a bounce [-]: U(0.15, 0.35)
    #: least observation noise [m] RMS in any direction for a covariance that comes with an
    #: observation (not applied to noise_along / noise_across)
    min_noise: float = 0.0005
    #: the ball; its drag coefficient is the drag's prior mean: 0.42, the middle of the real
    #: flights' 0.29-0.55 (and of the calibrated simulator's range)
    ball: BallParams = field(default_factory=lambda: BallParams(drag_coefficient=0.42))
    #: contact model: the middle of the calibrated simulator's e and mu ranges
    table: TableParams = field(default_factory=lambda: TableParams(restitution=0.94,
                                                                   friction=0.25))
    #: prior sd of the drag coefficient C_D about ``ball.drag_coefficient`` [-]: the sd of
    #: U(0.29, 0.55); 0 keeps the drag fixed at the ball's. Chosen on validation seed 1500 and
    #: the real development set (0.075 and 0.1 score alike; docs/PREDICTORS_PHYSICS.md)
    drag_sd: float = 0.075

    @property
    def k_d_per_c_d(self) -> float:
        """k_d [1/m] per unit of C_D for this ball (rho A / (2 m))."""
        b = self.ball
        return b.air_density * b.area / (2.0 * b.mass)

    def __post_init__(self) -> None:
        for name in ('noise_along', 'noise_across'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'EkfConfig.{name} must be > 0, got {getattr(self, name)!r}')
        for name in ('accel_noise', 'spin_noise', 'topspin_sd', 'sidespin_sd', 'along_sd',
                     'restitution_sd', 'friction_sd', 'min_noise', 'drag_sd'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'EkfConfig.{name} must be finite and >= 0, got {value!r}')


def step_with_drag(state: Tuple[float, ...], h: float, ball: BallParams) -> Tuple[float, ...]:
    """One RK4 step of the filter's state (p, v, w, k_d): the flight with its own k_d."""
    return rk4_step_tuple(state[0:9], h, ball, state[9]) + (state[9],)


@dataclass
class FilterBounce:
    """A table contact the filter went through: time, state just before and just after."""

    t: float
    before: TableState
    after: TableState


class BallEkf:
    """The 10-state EKF (p, v, w, k_d) over one flight; feed observations in time order
    with :meth:`add`."""

    def __init__(self, config: EkfConfig = EkfConfig()):
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget the flight."""
        self.t: Optional[float] = None
        self.x = np.zeros(STATE_SIZE)
        self.P = np.eye(STATE_SIZE)
        self.n = 0
        #: log-likelihood of the observations after the first two (the sum of each
        #: update's innovation log-density): how well the flight fits this filter's prior
        self.log_likelihood = 0.0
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
        return c.topspin_mean * n + c.sidespin_mean * z, cov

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
        p = np.zeros((STATE_SIZE, STATE_SIZE))
        p[0:3, 0:3] = r2
        p[0:3, 3:6] = r2 / dt
        p[3:6, 0:3] = r2 / dt
        p[3:6, 3:6] = (r1 + r2) / dt ** 2 + half ** 2 * aw @ w_cov @ aw.T
        p[3:6, 6:9] = half * aw @ w_cov
        p[6:9, 3:6] = p[3:6, 6:9].T
        p[6:9, 6:9] = w_cov
        # the drag: its prior, and the half-step drag deceleration it puts in the velocity
        k_d = c.ball.k_d
        var_kd = (c.drag_sd * c.k_d_per_c_d) ** 2
        p[9, 9] = var_kd
        p[3:6, 9] = -half * float(np.linalg.norm(chord)) * chord * var_kd
        p[9, 3:6] = p[3:6, 9]
        self.x = np.concatenate([z2, chord + acc, w_mean, [k_d]])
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
        f = transition_matrix(x[3:6], x[6:9], h, self.config.ball, float(x[9]))
        q = self._process_noise(h)
        self.P = f @ self.P @ f.T if q is None else f @ self.P @ f.T + q

    def _propagate(self, h: float) -> None:
        c = self.config
        ball, table = c.ball, c.table
        s0 = tuple(self.x.tolist())
        s1 = step_with_drag(s0, h, ball)
        r = ball.radius
        if s0[2] >= r > s1[2]:
            tau = hermite_root(s0[2], s0[5], s1[2], s1[5], h, r)
            sc = step_with_drag(s0, tau, ball) if tau > 0.0 else s0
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
                    xa = np.array(step_with_drag(after, rest, ball))
                self.x = xa
                return
        self._covariance_step(self.x, h)
        self.x = np.array(s1)

    def _update(self, z: np.ndarray, r: Optional[np.ndarray]) -> None:
        if r is None:
            r = self._noise(self.x[3:6])
        p = self.P
        s = (p[0:3, 0:3] + r).tolist()
        s_inv = _inv3(s)
        y = z - self.x[0:3]
        det = _det3(s)
        if det > 0.0:
            self.log_likelihood -= 0.5 * (float(y @ s_inv @ y) + math.log(det)
                                          + 3.0 * _LOG_2PI)
        k = p[:, 0:3] @ s_inv
        self.x = self.x + k @ y
        p = p - k @ p[0:3, :]
        self.P = 0.5 * (p + p.T)
