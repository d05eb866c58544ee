"""Spin estimation from a ball's observed flight: paper 002 (Eqs 17-28) and paper 003 (Eq 7).

Both estimators work on a short window of observed positions in the ``table`` frame and
use the project's flight model ``a = g - k_d |v| v + k_m (w x v)`` with nominal k_d, k_m
(:class:`pp_physics.params.BallParams`); the spin they return is therefore the spin that,
with the *nominal* Magnus constant, explains the observed curvature (a ball whose true C_M
is 20 % higher shows up with a 20 % higher estimate: only k_m w is observable in flight).

**Paper 002** keeps the spin constant in the ball frame {B}: Y_b along the velocity, pointed
toward the opponent (sgn of v_x), X_b horizontal (toward the robot's right for a ball coming
at the robot), Z_b = X_b x Y_b. Its Magnus acceleration (Eqs 10-16) is
``k_m (q1 X_b + q2 Z_b) x v`` with ``(q1, q2) = |w| (w_x, w_z) / w_xz`` in {B}; Eq 17 is a
linear system in (q1, q2) per pair of adjacent sample velocities (from the derivative of the
second-order polynomial fit, Eq 19), solved by least squares over all pairs; Eqs 20-28 turn
(q1, q2) into the spin vector in {B}: |w| = |q| (Eq 20), w_x : w_z = q1 : q2 (Eq 21), and the
along-velocity part w_y from the orthogonality of the Magnus force and the spin (Eqs 22-26,
``n1 w_x + n2 w_y + n3 w_z = 0`` with n the residual acceleration in {B}), normalised to |w|
(Eqs 27-28). The vector equations are written coordinate-free, so they are the paper's
equations in its reference frame {R} (x = Y_r, y = -X_r, z = Z_r) without converting.

**Paper 003** estimates the spin by minimising Eq 7, the accumulated mean prediction error
of the flights started at each of the N recent observations and predicted up to the
current one; see :func:`estimate_spin_paper003`.
"""

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from pp_physics.params import BallParams

_EPS = 1e-9


def poly_fit_ascending(t: np.ndarray, p: np.ndarray, order: int, tc: float) -> np.ndarray:
    """Least-squares polynomial fit of each coordinate in time ``t - tc`` (paper 002, Eq 18).

    Returns the coefficients ``c`` (order + 1, 3) in ascending powers, with
    ``p(t) = sum_i c[i] (t - tc)^i``: ``c[0]`` is the position and ``c[1]`` the velocity at
    ``tc``. (The ANN predictors' coefficient sets are the other way round, highest power
    first: :mod:`pp_predict.ann.poly`.)
    """
    dt = np.asarray(t, dtype=float) - tc
    vander = np.vander(dt, order + 1, increasing=True)
    coef, *_ = np.linalg.lstsq(vander, np.asarray(p, dtype=float), rcond=None)
    return coef


def poly_position_ascending(coef: np.ndarray, dt) -> np.ndarray:
    """Position of :func:`poly_fit_ascending` coefficients at ``dt = t - tc`` (scalar or (M,))."""
    dt = np.asarray(dt, dtype=float)
    powers = np.stack([dt ** i for i in range(len(coef))], axis=-1)
    return powers @ coef


def poly_velocity_ascending(coef: np.ndarray, dt) -> np.ndarray:
    """Velocity (Eq 19) of :func:`poly_fit_ascending` coefficients at ``dt = t - tc``."""
    dt = np.asarray(dt, dtype=float)
    if len(coef) < 2:
        return np.zeros(np.shape(dt) + (3,))
    powers = np.stack([i * dt ** (i - 1) for i in range(1, len(coef))], axis=-1)
    return powers @ coef[1:]


def ball_frame(v: np.ndarray) -> np.ndarray:
    """Paper 002's ball frame {B} (Eqs 1-5) for velocity ``v``: columns X_b, Y_b, Z_b.

    Y_b = sgn(v_x) v / |v| (toward the opponent), X_b = sgn(v_x) (v_y, -v_x, 0) / v_xy
    (horizontal), Z_b = X_b x Y_b. A purely vertical velocity uses X_b = -y.
    """
    vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    vxy = math.hypot(vx, vy)
    s = 1.0 if vx >= 0.0 else -1.0
    if speed < _EPS:
        return np.eye(3)
    yb = np.array([vx, vy, vz]) * (s / speed)
    if vxy < _EPS:
        xb = np.array([0.0, -1.0, 0.0])
    else:
        xb = np.array([s * vy / vxy, -s * vx / vxy, 0.0])
    zb = np.cross(xb, yb)
    return np.column_stack([xb, yb, zb])


def magnus_q(w_b: np.ndarray) -> Tuple[float, float]:
    """(q1, q2) = |w| (w_x, w_z) / w_xz of a {B} spin: what Eq 16 uses in flight."""
    wx, wy, wz = float(w_b[0]), float(w_b[1]), float(w_b[2])
    wxz = math.hypot(wx, wz)
    if wxz < _EPS:
        return 0.0, 0.0
    norm = math.sqrt(wx * wx + wy * wy + wz * wz)
    return norm * wx / wxz, norm * wz / wxz


def paper002_acceleration(vx: float, vy: float, vz: float,
                          k: Tuple[float, float, float, float, float]
                          ) -> Tuple[float, float, float]:
    """Eq 16's acceleration: g - k_d |v| v + k_m (q1 X_b + q2 Z_b) x v, in the table frame.

    ``k`` = (q1, q2, k_d, k_m, gravity) (:func:`magnus_q` of the {B} spin and the ball's
    constants): the argument convention of :func:`pp_physics.flight.rk4_stages`.
    """
    q1, q2, kd, km, g = k
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    vxy = math.sqrt(vx * vx + vy * vy)
    ax = -kd * speed * vx
    ay = -kd * speed * vy
    az = -g - kd * speed * vz
    if vxy > _EPS and (q1 != 0.0 or q2 != 0.0):
        s = 1.0 if vx >= 0.0 else -1.0
        # X_b x v = s (-v_x v_z, -v_y v_z, v_xy^2) / v_xy and Z_b x v = |v| (-v_y, v_x, 0) / v_xy
        # (X_b = s (v_y, -v_x, 0) / v_xy, Z_b = X_b x Y_b): the table-frame form of Eq 11
        c1 = km * q1 * s / vxy
        c2 = km * q2 * speed / vxy
        ax -= c1 * vx * vz + c2 * vy
        ay += c2 * vx - c1 * vy * vz
        az += c1 * vxy * vxy
    return ax, ay, az


def ball_frames(v: np.ndarray) -> np.ndarray:
    """:func:`ball_frame` of each row of ``v`` (K, 3): (K, 3, 3), columns X_b, Y_b, Z_b."""
    v = np.asarray(v, dtype=float)
    speed = np.maximum(np.linalg.norm(v, axis=1), _EPS)
    vxy = np.hypot(v[:, 0], v[:, 1])
    s = np.where(v[:, 0] >= 0.0, 1.0, -1.0)
    yb = v * (s / speed)[:, None]
    safe = np.maximum(vxy, _EPS)
    xb = np.stack([s * v[:, 1] / safe, -s * v[:, 0] / safe, np.zeros(len(v))], axis=1)
    xb[vxy < _EPS] = (0.0, -1.0, 0.0)
    zb = np.cross(xb, yb)
    return np.stack([xb, yb, zb], axis=2)


@dataclass(frozen=True)
class Paper002SpinConfig:
    """Settings of paper 002's least-squares spin estimate."""

    #: largest |w_y| / |w| kept from Eqs 22-26 (the along-velocity spin is fixed only by
    #: the residual of the drag model, so it is clipped; 1.0 keeps whatever it gives)
    max_along_ratio: float = 0.5
    #: spins larger than this [rad/s] are scaled down to it (a noisy fit can ask for more)
    max_spin: float = 800.0


def estimate_spin_paper002(t: np.ndarray, coef: np.ndarray, tc: float,
                           ball: BallParams = BallParams(),
                           config: Paper002SpinConfig = Paper002SpinConfig()) -> np.ndarray:
    """Spin in {B} [rad/s] from a polynomial fit by paper 002's Eqs 17-28.

    Args:
        t: the sample times (K,) [s] the polynomial was fitted on; adjacent pairs give the
            equations of Eq 17 with T_s = t[k + 1] - t[k].
        coef: :func:`poly_fit_ascending` coefficients (second order in the paper).
        tc: the time origin of ``coef``.
        ball: k_d, k_m and gravity of the model.
        config: clipping of the ill-determined parts.

    Returns:
        The spin (w_x, w_y, w_z) in the ball frame {B} (constant during the flight).
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return np.zeros(3)
    kd, km, g = ball.k_d, ball.k_m, ball.gravity
    if km <= 0.0:
        return np.zeros(3)
    vel = poly_velocity_ascending(coef, t - tc)
    v = vel[:-1]
    ts = np.diff(t)[:, None]
    # Eq 17 for each adjacent pair k: m_k = A_k (q1, q2) with
    # m_k = v(k+1) - v(k) + k_d |v(k)| v(k) T_s + g T_s z and A_k = k_m T_s [X_b x v, Z_b x v]
    m = vel[1:] - v + kd * np.linalg.norm(v, axis=1, keepdims=True) * v * ts
    m[:, 2] += g * ts[:, 0]
    frames = ball_frames(v)
    a = km * ts[:, :, None] * np.stack([np.cross(frames[:, :, 0], v),
                                        np.cross(frames[:, :, 2], v)], axis=2)
    q, *_ = np.linalg.lstsq(a.reshape(-1, 2), m.reshape(-1), rcond=None)
    q1, q2 = float(q[0]), float(q[1])
    norm = math.hypot(q1, q2)                                   # Eq 20
    if norm < _EPS:
        return np.zeros(3)
    # Eqs 22-26 in least-squares form over the pairs: n1 w_x + n2 w_y + n3 w_z = 0 with
    # (w_x, w_z) proportional to (q1, q2); n = R^T m are the residuals in {B} (Eq 25)
    n = np.einsum('kij,ki->kj', frames, m)
    num = -float(np.sum(n[:, 1] * (n[:, 0] * q1 + n[:, 2] * q2)))
    den = float(np.sum(n[:, 1] ** 2))
    wy = num / den if den > _EPS * _EPS else 0.0
    lim = config.max_along_ratio * norm
    wy = max(-lim, min(lim, wy))
    e = np.array([q1, wy, q2])                                  # Eq 26 times w_z
    w_b = e * (norm / np.linalg.norm(e))                        # Eqs 27-28
    spin = float(np.linalg.norm(w_b))
    if spin > config.max_spin:
        w_b *= config.max_spin / spin
    return w_b


@dataclass(frozen=True)
class Paper003SpinConfig:
    """Settings of paper 003's prediction-error spin estimate (Eq 7)."""

    iterations: int = 1             #: Gauss-Newton passes (each one batch of rollouts)
    irls_iterations: int = 4        #: reweightings for Eq 7's (unsquared) distances
    #: ridge toward zero spin, relative to the mean curvature of the fit: it fixes the spin
    #: along the velocity (which no flight can show) and barely touches the rest
    ridge: float = 0.05
    error_floor: float = 0.0005     #: [m] smallest distance in the IRLS weights


def _start_weights(n: int) -> np.ndarray:
    """Weight of the prediction started m samples before the current one in Eq 7.

    E = sum_{i=1..N} (1/i) sum_{j=0..i-1} e_j, so e_m carries sum_{i=m+1..N} 1/i.
    """
    inv = 1.0 / np.arange(1, n + 1)
    return np.array([inv[m:].sum() for m in range(n)])


def _skew_batch(a: np.ndarray) -> np.ndarray:
    """[a]x for each row of a (P, 3): (P, 3, 3)."""
    out = np.zeros(a.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -a[..., 2], a[..., 1]
    out[..., 1, 0], out[..., 1, 2] = a[..., 2], -a[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -a[..., 1], a[..., 0]
    return out


def _midpoint_batch(p: np.ndarray, v: np.ndarray, w: np.ndarray, h: float, kd: float,
                    km: float, g: float) -> Tuple[np.ndarray, np.ndarray]:
    """One explicit midpoint step of many balls (rows) sharing the constant spin ``w``.

    Over Eq 7's horizons (at most the window, ~0.2 s in 6 ms steps) it stays within
    0.05 mm of RK4, far below the observation noise, at half the cost.
    """
    mt = km * np.array([[0.0, w[2], -w[1]], [-w[2], 0.0, w[0]], [w[1], -w[0], 0.0]])

    def acc(u: np.ndarray) -> np.ndarray:               # g - k_d |u| u + k_m (w x u)
        a = u @ mt - (kd * np.sqrt(np.einsum('ij,ij->i', u, u)))[:, None] * u
        a[:, 2] -= g
        return a

    vm = v + (0.5 * h) * acc(v)
    return p + h * vm, v + h * acc(vm)


def estimate_spin_paper003(t: np.ndarray, p: np.ndarray, starts_p: np.ndarray,
                           starts_v: np.ndarray, ball: BallParams = BallParams(),
                           config: Paper003SpinConfig = Paper003SpinConfig(),
                           w0: Optional[np.ndarray] = None) -> Tuple[np.ndarray, float]:
    """Spin [rad/s] (table frame) minimising paper 003's Eq 7 over the observations.

    For each observation j of the window but the last, the flight is started at time t[j]
    from (``starts_p[j]``, ``starts_v[j]``) with spin w and predicted (explicit midpoint
    rule, one step per observation interval, all starts in one batch) to every later
    observation; e_m is the
    mean distance between predicted and measured positions of the start m samples before
    the current one, and E(w) = sum_i (1/i) sum_{j<i} e_j (Eq 7). Each Gauss-Newton pass
    linearises the predictions in w with the Magnus term's sensitivity
    ``dp(t_j + tau)/dw = -k_m [v_j tau^2 / 2 + a_j tau^3 / 6]x`` and minimises the sum of
    distances by iteratively reweighted least squares, with a small ridge toward zero for
    the spin along the velocity, which the flight does not show.

    Args:
        t: observation times (N,) [s].
        p: measured positions (N, 3) [m].
        starts_p, starts_v: start positions and velocities (N, 3) at each t[j].
        ball: the flight model's constants.
        config: solver settings.
        w0: starting spin (table frame), zero by default.

    Returns:
        (spin (3,), E at that spin [m]).
    """
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float)
    n = len(t)
    w = np.zeros(3) if w0 is None else np.asarray(w0, dtype=float).copy()
    if n < 3:
        return w, 0.0
    starts = n - 1                                  # every observation but the current one
    weights_m = _start_weights(n)                   # index m = samples before the current
    pair_s, pair_i = np.triu_indices(n, k=1)        # start s, target i > s
    m_of_s = (n - 1) - pair_s
    base_w = weights_m[m_of_s] / m_of_s             # e_m is a mean over its m targets
    tau = (t[pair_i] - t[pair_s])[:, None]
    targets = p[pair_i]
    sv = np.asarray(starts_v, dtype=float)[:starts]
    sp = np.asarray(starts_p, dtype=float)[:starts]
    g = np.array([0.0, 0.0, -ball.gravity])
    energy = 0.0
    for _ in range(max(1, config.iterations)):
        pos, vel = sp.copy(), sv.copy()
        pred = np.zeros((starts, n, 3))
        for k in range(n - 1):
            pos[k], vel[k] = sp[k], sv[k]           # start k joins at its own time
            pos, vel = _midpoint_batch(pos, vel, w, float(t[k + 1] - t[k]), ball.k_d,
                                       ball.k_m, ball.gravity)
            pred[:, k + 1] = pos
        base = pred[pair_s, pair_i]
        v_s = sv[pair_s]
        speed = np.linalg.norm(v_s, axis=1, keepdims=True)
        acc = g - ball.k_d * speed * v_s + ball.k_m * np.cross(w, v_s)
        jac = -ball.k_m * _skew_batch(v_s * tau ** 2 / 2.0 + acc * tau ** 3 / 6.0)
        resid0 = targets - base                     # measured - predicted
        dw = np.zeros(3)
        for _ in range(max(1, config.irls_iterations)):
            r = resid0 - jac @ dw
            dist = np.maximum(np.sqrt(np.einsum('pi,pi->p', r, r)), config.error_floor)
            wt = base_w / dist
            jw = jac * wt[:, None, None]
            jtj = np.einsum('pij,pik->jk', jw, jac)
            jtr = np.einsum('pij,pi->j', jw, resid0)
            lam = config.ridge * float(np.trace(jtj)) / 3.0
            dw = np.linalg.solve(jtj + lam * np.eye(3), jtr - lam * w)
        w = w + dw
        r = resid0 - jac @ dw
        energy = float(np.sum(base_w * np.linalg.norm(r, axis=1)))
    return w, energy
