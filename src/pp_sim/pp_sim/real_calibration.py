"""Sim-to-real calibration: drag, lift, rebound and noise fitted to recorded real flights.

The core of `pp sim calibrate-real FILE` (plain numpy). Per flight of a trajectory CSV (one
bounce on the robot's half, ``table`` frame):

1. Split at the lowest sample (the bounce): the samples more than ``bounce_gap`` before it are
   the incoming segment, those more than ``bounce_gap`` after it and at most ``post_window``
   after it the outgoing one.
2. Incoming segment: Levenberg-Marquardt fit of the flight model of :mod:`pp_physics.flight`,
   ``a = g - k_d |v| v + m x v`` with m = k_m w, over p0, v0, m (3) and k_d (10 parameters).
   Every flight is flown in one batch through :func:`pp_physics.flight.rk4_stages` (step
   ``step``), positions at the sample times by cubic Hermite interpolation of the nodes, and
   the Jacobian by complex step (one complex flight per free parameter, exact to rounding).
3. Outgoing segment: p0, v0 and m free (m under a Gaussian prior around 0 of SD
   ``magnus_prior``, so that a short segment leaves it near 0), k_d of the incoming fit. The
   spin a bounce gives the ball bends the outgoing flight by centimetres within 0.2 s:
   without m the contact velocity after the bounce comes out biased (e by -0.01 to -0.02).
4. Contact: the incoming fit flown forward and the outgoing one backward to z = ball radius
   give v_in, v_out; the two contact times must agree within ``max_contact_gap``.

What is identified: C_D = 2 m k_d / (rho A); the Magnus vector across the flight,
``|m_perp| = k_m |w_perp|`` [1/s]. The lift coefficient C_M and the spin magnitude appear only
as their product, so C_M is not identified: lift is checked by the fit residual only, and the
spin used for the rebound is ``w = m_perp / k_m`` at the nominal C_M. The spin's component
along the flight (the launch direction) has no Magnus effect, is unobservable and is removed.

Rebound figures: e = -v_out,z / v_in,z and the horizontal speed kept; the least-squares
(e, mu) of :func:`pp_physics.contacts.table_rebound` (grid search) with its velocity residual,
beside the residual at reference settings; a linear rebound
``v_out = A [v_in,x, v_in,y, v_in,z, r w_x, r w_y, 1]`` with its leave-one-out residual; and
what each rebound's velocity costs at the strike plane x = ``strike_x`` (the flight from the
contact with the flight's own k_d and outgoing m, against the recorded crossing; a ball that
never reaches the plane counts as an infinite error).

The linear rebound file (:func:`pp_sim.real_calibration_report.rebound_model`,
``--rebound-out``) is strict JSON::

    {"regressors": ["v_in_x", "v_in_y", "v_in_z", "r_w_x", "r_w_y", "1"],
     "coef": [[6 numbers], [6], [6]],     # rows: v_out x, y, z [m/s]; v_out = coef @ x
     "residual_rms": [x, y, z],           # leave-one-out residual RMS [m/s]
     "n": flights, "source": "<sha256 of FILE>", "radius": r [m],
     "regressor_min": [6], "regressor_max": [6],   # the range the fit saw
     "units": ..., "spin": how w is obtained (m_perp / k_m at the nominal C_M, along-flight
     part removed)}

Fitted on one launcher's narrow spread of v_in, the coefficients are not physical (on the
real development set the v_out,x row has a slope of about 3.8 on v_in,x and an intercept of
18 m/s): a predictor using the file should refuse regressors outside the fitted range.
"""

import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_physics.contacts import table_rebound_details
from pp_physics.flight import rk4_stages
from pp_physics.geometry import BOUNCE_Z_RECORDED
from pp_physics.params import BallParams, TableParams
from pp_common.trajectory_io import ObservedTrajectory

#: Contact settings the fitted (e, mu) are compared with: the library's nominal table (the
#: predictors' model) and the centre of the simulator's ranges before calibration.
REFERENCE_CONTACTS = (('library nominal', 0.90, 0.20), ('old sim centre', 0.93, 0.20))
REGRESSORS = ('v_in_x', 'v_in_y', 'v_in_z', 'r_w_x', 'r_w_y', '1')
_EPS = 1e-30                    # complex step
_NOISE = 0.002                  # [m] position noise the priors are weighed against


@dataclass(frozen=True)
class FitConfig:
    """Settings of the per-flight fit (times [s], lengths [m])."""

    bounce_gap: float = 0.008       #: samples this close to the lowest one are left out
    post_window: float = 0.30       #: outgoing samples at most this long after the bounce
    min_incoming: int = 15          #: fewer incoming samples: flight skipped
    min_outgoing: int = 6           #: fewer outgoing samples: flight skipped
    step: float = 0.001             #: RK4 step
    iterations: int = 30            #: Levenberg-Marquardt iterations at most
    max_rms: float = 0.010          #: a segment fitted worse than this: flight skipped
    max_contact_gap: float = 0.010  #: incoming and outgoing contact times apart by more
    strike_x: float = 0.2           #: strike plane of the rebound check
    magnus_prior: float = 0.5       #: SD of k_m w after the bounce around 0 [1/s]
    ball: BallParams = field(default_factory=BallParams)

    def __post_init__(self) -> None:
        for name in ('bounce_gap', 'post_window', 'step', 'max_rms', 'max_contact_gap',
                     'magnus_prior'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'FitConfig.{name} must be a finite number > 0, got {value!r}')
        if self.min_incoming < 12 or self.min_outgoing < 4 or self.iterations < 1:
            raise ValueError('FitConfig: min_incoming >= 12, min_outgoing >= 4 and '
                             'iterations >= 1 are required')
        if not math.isfinite(self.strike_x):
            raise ValueError(f'FitConfig.strike_x must be finite, got {self.strike_x!r}')


# --- batched flight, Hermite interpolation, crossings ------------------------------------

def _acc(vx, vy, vz, k):
    kd, mx, my, mz, g = k
    s = kd * np.sqrt(vx * vx + vy * vy + vz * vz)
    return (-s * vx + my * vz - mz * vy, -s * vy + mz * vx - mx * vz,
            -g - s * vz + mx * vy - my * vx)


def _fly(theta: np.ndarray, n_steps: int, h: float, gravity: float) -> np.ndarray:
    """Nodes (n_steps + 1, 6, B) of p, v for parameters theta (B, 10); h < 0 flies back."""
    nodes = np.empty((n_steps + 1, 6, theta.shape[0]), dtype=theta.dtype)
    state = tuple(theta[:, i] for i in range(6))
    nodes[0] = state
    k = (theta[:, 9], theta[:, 6], theta[:, 7], theta[:, 8], gravity)
    for i in range(n_steps):
        state = rk4_stages(*state, h, _acc, k, k, k)
        nodes[i + 1] = state
    return nodes


def _hermite(nodes: np.ndarray, h: float, k: np.ndarray, s: np.ndarray,
             batch: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Position and velocity (..., 3) at node interval k, fraction s, of batch entries."""
    a = nodes[k, :, batch]
    b = nodes[k + 1, :, batch]
    s = s[..., None]
    s2, s3 = s * s, s * s * s
    p = ((2 * s3 - 3 * s2 + 1) * a[..., :3] + (s3 - 2 * s2 + s) * h * a[..., 3:]
         + (3 * s2 - 2 * s3) * b[..., :3] + (s3 - s2) * h * b[..., 3:])
    v = ((6 * s2 - 6 * s) * a[..., :3] / h + (3 * s2 - 4 * s + 1) * a[..., 3:]
         + (6 * s - 6 * s2) * b[..., :3] / h + (3 * s2 - 2 * s) * b[..., 3:])
    return p, v


def _at_times(nodes: np.ndarray, h: float, tau: np.ndarray,
              batch: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Position and velocity at times tau (B, S) after the start of each flight."""
    u = np.clip(tau / h, 0.0, nodes.shape[0] - 1.0)
    k = np.minimum(np.floor(u).astype(int), nodes.shape[0] - 2)
    return _hermite(nodes, h, k, u - k, batch)


def _crossing(nodes: np.ndarray, h: float, axis: int, level: np.ndarray
              ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First downward crossing of coordinate `axis` through `level` (B,) along the flight.

    Returns (tau, p, v): time after the start (negative when flown back), position and
    velocity; NaN where the flight never crosses.
    """
    x = nodes[:, axis, :].real - level
    hit = (x[:-1] > 0.0) & (x[1:] <= 0.0)
    found = hit.any(axis=0)
    k = np.where(found, np.argmax(hit, axis=0), 0)
    batch = np.arange(nodes.shape[2])
    real = nodes.real
    lo, hi = np.zeros(len(k)), np.ones(len(k))
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        above = _hermite(real, h, k, mid, batch)[0][:, axis] > level
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    p, v = _hermite(real, h, k, hi, batch)
    tau = (k + hi) * h
    nan = ~found
    tau[nan], p[nan], v[nan] = np.nan, np.nan, np.nan
    return tau, p, v


def _n_steps(duration: float, h: float) -> int:
    return max(2, int(math.ceil(duration / abs(h))) + 1)


def fit_segments(times: Sequence[np.ndarray], points: Sequence[np.ndarray],
                 theta0: np.ndarray, free: Sequence[int], step: float, iterations: int,
                 gravity: float, prior: Optional[Sequence[float]] = None
                 ) -> Tuple[np.ndarray, np.ndarray]:
    """Least-squares flight parameters of several segments at once.

    Args:
        times: per segment, sample times (N_i,) [s] from the segment's start (>= 0).
        points: per segment, observed positions (N_i, 3) [m].
        theta0: start values (F, 10): p0, v0, m = k_m w, k_d.
        free: indices of theta that are fitted; the others stay fixed.
        step: RK4 step [s].
        iterations: Levenberg-Marquardt iterations at most.
        gravity: [m/s^2].
        prior: per free parameter, the SD of a Gaussian prior around its start value
            (inf: none), against a position noise of 2 mm; it keeps a parameter the segment
            hardly resolves near its start.

    Returns:
        (theta (F, 10), residual (F, S, 3) observed minus model, zero-padded past N_i).
    """
    n_seg, n_free = len(times), len(free)
    size = max(len(t) for t in times)
    tau = np.zeros((n_seg, size))
    obs = np.zeros((n_seg, size, 3))
    mask = np.zeros((n_seg, size), bool)
    for i, (t, z) in enumerate(zip(times, points)):
        tau[i, :len(t)], obs[i, :len(t)], mask[i, :len(t)] = t, z, True
    n_steps = _n_steps(float(tau.max()), step)
    free = np.asarray(free)
    batch = np.arange(n_seg * n_free).reshape(n_seg, n_free, 1)
    tau_b = np.repeat(tau[:, None, :], n_free, axis=1)

    def evaluate(theta):
        th = np.repeat(theta[:, None, :].astype(complex), n_free, axis=1)
        th[:, np.arange(n_free), free] += 1j * _EPS
        nodes = _fly(th.reshape(-1, 10), n_steps, step, gravity)
        pos = _at_times(nodes, step, tau_b, batch)[0]          # (F, n_free, S, 3)
        res = np.where(mask[..., None], obs - pos[:, 0].real, 0.0)
        jac = np.where(mask[:, None, :, None], pos.imag / _EPS, 0.0)
        return res, jac

    theta = np.array(theta0, dtype=float)
    weight = (_NOISE / np.asarray(prior if prior is not None else [np.inf] * n_free)) ** 2

    def penalty(th):
        return np.sum(weight * (th[:, free] - theta0[:, free]) ** 2, axis=1)

    res, jac = evaluate(theta)
    cost = np.sum(res ** 2, axis=(1, 2)) + penalty(theta)
    lam = np.full(n_seg, 1e-4)
    for _ in range(iterations):
        jtj = np.einsum('fjsc,fksc->fjk', jac, jac) + np.diag(weight)
        grad = (np.einsum('fjsc,fsc->fj', jac, res)
                - weight * (theta[:, free] - theta0[:, free]))
        scale = np.sqrt(np.maximum(np.einsum('fjj->fj', jtj), 1e-300))
        a = jtj / scale[:, :, None] / scale[:, None, :]
        a = a + lam[:, None, None] * np.eye(n_free)
        d = np.linalg.solve(a, (grad / scale)[..., None])[..., 0] / scale
        trial = theta.copy()
        trial[:, free] += d
        res_t, jac_t = evaluate(trial)
        cost_t = np.sum(res_t ** 2, axis=(1, 2)) + penalty(trial)
        better = np.isfinite(cost_t) & (cost_t <= cost)
        theta[better], res[better], jac[better] = trial[better], res_t[better], jac_t[better]
        done = better & (cost - cost_t <= 1e-10 * cost + 1e-16)
        cost = np.where(better, cost_t, cost)
        lam = np.where(better, np.maximum(lam / 5.0, 1e-12), lam * 8.0)
        if np.all(done | (lam > 1e8)):
            break
    return theta, res


# --- per-flight fit -----------------------------------------------------------------------

@dataclass
class FlightFit:
    """What the fit found for one flight (SI units; m = k_m w [1/s])."""

    traj_id: int
    group: str
    theta_in: np.ndarray            #: p0, v0, m, k_d of the incoming segment (at its start)
    c_d: float
    magnus_perp: float              #: |m| across the launch direction [1/s]
    spin: np.ndarray                #: m_perp / k_m at the nominal C_M [rad/s]
    along: np.ndarray               #: incoming residual along the fitted velocity [m]
    across: np.ndarray              #: incoming residual across it, per axis [m]
    rms_in: float
    rms_out: float
    p_in: np.ndarray                #: contact point of the incoming fit [m]
    v_in: np.ndarray                #: velocity at the contact [m/s]
    v_out: np.ndarray
    magnus_out: np.ndarray          #: m = k_m w of the outgoing fit [1/s]


def _start_values(t: np.ndarray, z: np.ndarray) -> np.ndarray:
    """p0, v0 from a quadratic through the first samples."""
    n = min(len(t), 20)
    coef = np.polyfit(t[:n] - t[0], z[:n], 2)
    return np.concatenate([coef[2], coef[1]])


def split_flight(traj: ObservedTrajectory, cfg: FitConfig
                 ) -> Tuple[Optional[np.ndarray], Optional[np.ndarray], str]:
    """(incoming mask, outgoing mask, '') or (None, None, reason) for one flight.

    A reason reads 'what: detail' (the report counts the reasons by what).
    """
    if len(traj) < cfg.min_incoming + cfg.min_outgoing:
        return None, None, f'too few samples: {len(traj)} in all'
    ib = int(np.argmin(traj.p[:, 2]))
    if traj.p[ib, 2] > BOUNCE_Z_RECORDED:
        return None, None, f'no bounce: lowest sample z = {traj.p[ib, 2]:.3f} m'
    tb = traj.t[ib]
    pre = traj.t < tb - cfg.bounce_gap
    post = (traj.t > tb + cfg.bounce_gap) & (traj.t <= tb + cfg.post_window)
    if pre.sum() < cfg.min_incoming:
        return None, None, (f'too few samples before the bounce: {pre.sum()} '
                            f'(need {cfg.min_incoming})')
    if post.sum() < cfg.min_outgoing:
        return None, None, (f'too few samples after the bounce: {post.sum()} '
                            f'(need {cfg.min_outgoing})')
    return pre, post, ''


def fit_flights(trajectories: Sequence[ObservedTrajectory], groups: Dict[int, str],
                cfg: FitConfig = FitConfig()) -> Tuple[List[FlightFit], List[Dict]]:
    """Fit every flight; returns (fits, skipped) with skipped = [{traj_id, group, reason}]."""
    ball = cfg.ball
    skipped, keep = [], []
    for tr in trajectories:
        pre, post, why = split_flight(tr, cfg)
        group = groups.get(tr.traj_id, 'all')
        if why:
            skipped.append({'traj_id': tr.traj_id, 'group': group, 'reason': why})
        else:
            keep.append((tr, group, pre, post))
    if not keep:
        return [], skipped
    g, h, r = ball.gravity, cfg.step, ball.radius
    t_in = [tr.t[pre] - tr.t[pre][0] for tr, _, pre, _ in keep]
    th0 = np.array([np.concatenate([_start_values(tr.t[pre], tr.p[pre]), [0, 0, 0, ball.k_d]])
                    for tr, _, pre, _ in keep])
    th_in, res_in = fit_segments(t_in, [tr.p[pre] for tr, _, pre, _ in keep], th0,
                                 range(10), h, cfg.iterations, g)
    t_out = [tr.t[post] - tr.t[post][0] for tr, _, _, post in keep]
    th1 = np.array([np.concatenate([_start_values(tr.t[post], tr.p[post]), [0, 0, 0, k[9]]])
                    for (tr, _, _, post), k in zip(keep, th_in)])
    th_out, res_out = fit_segments(t_out, [tr.p[post] for tr, _, _, post in keep], th1,
                                   range(9), h, cfg.iterations, g,
                                   [np.inf] * 6 + [cfg.magnus_prior] * 3)
    # contacts: incoming flown forward past the first outgoing sample, outgoing flown back
    start_in = np.array([tr.t[pre][0] for tr, _, pre, _ in keep])
    start_out = np.array([tr.t[post][0] for tr, _, _, post in keep])
    span = float(np.max(start_out - start_in)) + 0.03
    nodes_in = _fly(th_in, _n_steps(span, h), h, g)
    tc_in, pc_in, vc_in = _crossing(nodes_in, h, 2, np.full(len(keep), r))
    back = float(np.max(start_out - np.array([tr.t[pre][-1] for tr, _, pre, _ in keep]))) + 0.03
    tc_out, _, vc_out = _crossing(_fly(th_out, _n_steps(back, h), -h, g), -h, 2,
                                  np.full(len(keep), r))
    # residual along and across the fitted incoming velocity
    tau_pad = np.zeros(res_in.shape[:2])
    for i, t in enumerate(t_in):
        tau_pad[i, :len(t)] = t
    vel = _at_times(nodes_in, h, tau_pad, np.arange(len(keep))[:, None])[1]
    fits = []
    for i, (tr, group, pre, post) in enumerate(keep):
        n_in, n_out = len(t_in[i]), len(t_out[i])
        rms_in = float(np.sqrt(np.mean(res_in[i, :n_in] ** 2) * 3))
        rms_out = float(np.sqrt(np.mean(res_out[i, :n_out] ** 2) * 3))
        c_d = float(th_in[i, 9] / ball.k_d * ball.drag_coefficient)
        gap = abs((start_in[i] + tc_in[i]) - (start_out[i] + tc_out[i]))
        why = ''
        if not max(rms_in, rms_out) <= cfg.max_rms:
            why = (f'fit residual too large: {1e3 * rms_in:.1f} mm before, '
                   f'{1e3 * rms_out:.1f} mm after the bounce (over {1e3 * cfg.max_rms:.0f} mm)')
        elif not 0.05 <= c_d <= 2.0:
            why = f'fitted C_D outside [0.05, 2]: {c_d:.3f}'
        elif not (np.isfinite(tc_in[i]) and np.isfinite(tc_out[i])):
            why = 'no contact: a fitted flight does not reach the table'
        elif not gap <= cfg.max_contact_gap:
            why = f'fits meet the table apart: {1e3 * gap:.1f} ms'
        if why:
            skipped.append({'traj_id': tr.traj_id, 'group': group, 'reason': why})
            continue
        u = vel[i, :n_in] / np.linalg.norm(vel[i, :n_in], axis=1, keepdims=True)
        along = np.sum(res_in[i, :n_in] * u, axis=1)
        across = np.linalg.norm(res_in[i, :n_in] - along[:, None] * u, axis=1) / math.sqrt(2)
        m = th_in[i, 6:9]
        u0 = th_in[i, 3:6] / np.linalg.norm(th_in[i, 3:6])
        m_perp = m - np.dot(m, u0) * u0
        fits.append(FlightFit(tr.traj_id, group, th_in[i].copy(), c_d,
                              float(np.linalg.norm(m_perp)), m_perp / ball.k_m, along, across,
                              rms_in, rms_out, pc_in[i], vc_in[i], vc_out[i],
                              th_out[i, 6:9].copy()))
    return fits, skipped


# --- rebound models -----------------------------------------------------------------------

def contact_residual(fits: Sequence[FlightFit], e: float, mu: float,
                     ball: BallParams) -> Tuple[np.ndarray, np.ndarray]:
    """(v_out of table_rebound(e, mu) minus the fitted v_out (n, 3), sliding (n,))."""
    v_in = np.array([f.v_in for f in fits])
    v_in[:, 2] = np.minimum(v_in[:, 2], 0.0)
    w = np.array([f.spin for f in fits])
    table = TableParams(restitution=e, friction=mu)
    v, _, rolling = table_rebound_details(v_in, w, ball, table)
    return v - np.array([f.v_out for f in fits]), ~np.asarray(rolling)


def fit_contact_model(fits: Sequence[FlightFit], ball: BallParams) -> Dict:
    """Least-squares (e, mu) of table_rebound over the flights: grid, then a finer grid.

    ``mu_range`` is the range of mu whose cost is within 1 % of the best at the fitted e: a
    bounce that leaves rolling does not depend on mu, so where most bounces roll mu is only
    bounded below (the upper end is then the grid's, 1.0).
    """
    def cost(e, mu):
        return float(np.sum(contact_residual(fits, e, mu, ball)[0] ** 2))

    _, e0, mu0 = min((cost(e, mu), e, mu) for e in np.linspace(0.70, 1.0, 31)
                     for mu in np.linspace(0.0, 0.8, 41))
    best, e, mu = min((cost(e, mu), e, mu)
                      for e in np.clip(np.round(e0 + np.linspace(-0.01, 0.01, 21), 4), 0, 1)
                      for mu in np.clip(np.round(mu0 + np.linspace(-0.02, 0.02, 21), 4), 0, 10))
    grid = np.linspace(0.0, 1.0, 101)
    near = grid[np.array([cost(e, m) for m in grid]) <= 1.01 * best + 1e-12]
    d, sliding = contact_residual(fits, e, mu, ball)
    return {'e': round(float(e), 4), 'mu': round(float(mu), 4),
            'mu_range': [float(near.min()), float(near.max())] if len(near) else [mu, mu],
            'residual_rms': rms_per_axis(d), 'sliding_share': float(np.mean(sliding))}


def regressors(fits: Sequence[FlightFit], radius: float) -> np.ndarray:
    """The linear rebound's regressors (n, 6) in the order of :data:`REGRESSORS`."""
    return np.array([[*f.v_in, radius * f.spin[0], radius * f.spin[1], 1.0] for f in fits])


def linear_rebound(fits: Sequence[FlightFit], radius: float) -> Dict:
    """v_out = coef @ [v_in, r w_x, r w_y, 1]: coefficients (3, 6), LOO predictions (n, 3)."""
    x = regressors(fits, radius)
    y = np.array([f.v_out for f in fits])
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    hat = np.einsum('ij,ji->i', x, np.linalg.pinv(x))
    loo = y - (y - x @ coef) / (1.0 - hat)[:, None]
    return {'coef': coef.T, 'loo': loo, 'residual_rms': rms_per_axis(loo - y)}


def strike_errors(fits: Sequence[FlightFit], trajectories: Dict[int, ObservedTrajectory],
                  v_out: np.ndarray, cfg: FitConfig) -> np.ndarray:
    """|(y, z)| error [m] at x = strike_x of the flight from the contact with v_out (n, 3).

    Against the recorded crossing after the bounce (linear between the two samples); NaN for
    flights whose record does not cross, inf where the model flight does not.
    """
    ref = np.full((len(fits), 2), np.nan)
    for i, f in enumerate(fits):
        tr = trajectories[f.traj_id]
        x, after = tr.p[:, 0], np.arange(len(tr)) > int(np.argmin(tr.p[:, 2]))
        k = np.nonzero(after[:-1] & (x[:-1] >= cfg.strike_x) & (x[1:] < cfg.strike_x))[0]
        if len(k):
            k = k[0]
            a = (x[k] - cfg.strike_x) / (x[k] - x[k + 1])
            ref[i] = (tr.p[k] + a * (tr.p[k + 1] - tr.p[k]))[1:]
    theta = np.array([[*f.p_in, *v, *f.magnus_out, f.theta_in[9]] for f, v in zip(fits, v_out)])
    theta[:, 2] += 1e-6
    nodes = _fly(theta, _n_steps(0.6, cfg.step), cfg.step, cfg.ball.gravity)
    _, p, _ = _crossing(nodes, cfg.step, 0, np.full(len(fits), cfg.strike_x))
    err = np.linalg.norm(p[:, 1:] - ref, axis=1)
    err[np.isnan(p[:, 0])] = np.inf
    err[np.isnan(ref[:, 0])] = np.nan
    return err


def rms_per_axis(d: np.ndarray) -> List[float]:
    """RMS of (n, k) values per column."""
    return [float(v) for v in np.sqrt(np.mean(np.asarray(d) ** 2, axis=0))]
