"""Fitting paper 002's rebound model (Eq 29) by least squares on observed training flights.

For each flight: the bounce sample (:func:`pp_predict.bounces.find_recorded_bounce`),
second-order fits of the ``segment`` samples before and after it (the bounce sample itself
is left out: it may lie on either side of the contact), the contact time as the mean of the
two fits' z = r roots, the in/out velocities from the fits' derivatives there (Eq 19) and
the in/out {B} spins by Eqs 17-28 on each side; then each row of Eq 29
(:mod:`pp_predict.physics.rebound_model`) by least squares over the flights.
"""

from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_common.trajectory_io import ObservedTrajectory
from pp_predict.bounces import find_recorded_bounce
from pp_predict.physics.paper002 import Paper002Config
from pp_predict.physics.rebound_model import (REBOUND_EQUATIONS, REBOUND_MODEL_FORMAT,
                                              rebound_regressors, to_paper_frame)
from pp_predict.spin import estimate_spin_paper002, poly_fit_ascending, poly_velocity_ascending


def _contact_time(coef: np.ndarray, tc: float, radius: float, t_guess: float
                  ) -> Optional[float]:
    """Root of the quadratic z(t) = radius nearest to ``t_guess``."""
    c0, c1, c2 = coef[0, 2] - radius, coef[1, 2], coef[2, 2]
    if abs(c2) > 1e-12:
        roots = np.roots([c2, c1, c0])
    elif abs(c1) > 1e-12:
        roots = np.array([-c0 / c1])
    else:
        return None
    roots = roots[np.isreal(roots)].real + tc
    if len(roots) == 0:
        return None
    return float(roots[np.argmin(np.abs(roots - t_guess))])


def rebound_pairs(trajectories: Sequence[ObservedTrajectory],
                  config: Paper002Config = Paper002Config(), segment: int = 12,
                  min_segment: int = 6) -> List[Tuple[np.ndarray, np.ndarray, np.ndarray,
                                                      np.ndarray]]:
    """(v_in, w_in_b, v_out, w_out_b) at the robot-side bounce of each training flight.

    See the module doc; flights without a usable bounce (fewer than ``min_segment`` samples
    on a side, fits whose contact times differ by more than 10 ms, or velocities that do
    not go down then up) are left out.
    """
    r = config.ball.radius
    pairs = []
    for traj in trajectories:
        b = find_recorded_bounce(traj.p, 0.0, config.table.net_x)
        if b is None:
            continue
        pre = slice(max(0, b - segment), b)
        post = slice(b + 1, min(len(traj.t), b + 1 + segment))
        if pre.stop - pre.start < min_segment or post.stop - post.start < min_segment:
            continue
        fits = []
        for sl in (pre, post):
            ts, ps = traj.t[sl], traj.p[sl]
            tc = float(np.mean(ts))
            coef = poly_fit_ascending(ts, ps, config.order, tc)
            fits.append((ts, tc, coef))
        roots = [_contact_time(coef, tc, r, float(traj.t[b])) for _, tc, coef in fits]
        if any(x is None for x in roots) or abs(roots[0] - roots[1]) > 0.01:
            continue
        t_c = 0.5 * (roots[0] + roots[1])
        (t_pre, tc_pre, c_pre), (t_post, tc_post, c_post) = fits
        v_in = poly_velocity_ascending(c_pre, t_c - tc_pre)
        v_out = poly_velocity_ascending(c_post, t_c - tc_post)
        if not (v_in[2] < 0.0 < v_out[2]):
            continue
        w_in = estimate_spin_paper002(t_pre, c_pre, tc_pre, config.ball, config.spin)
        w_out = estimate_spin_paper002(t_post, c_post, tc_post, config.ball, config.spin)
        pairs.append((v_in, w_in, v_out, w_out))
    return pairs


def fit_rebound_model(trajectories: List[ObservedTrajectory],
                      config: Paper002Config = Paper002Config(), segment: int = 12
                      ) -> Dict[str, object]:
    """Paper 002's Eq 29 fitted by least squares on observed training flights.

    Velocities are paper 002's {R} components (X_r = -y, Y_r = x, Z_r = z), spins are in the
    ball frame {B} of the velocity just before (in) and just after (out) the bounce; see
    :func:`rebound_pairs` for how they are obtained. Returns the model as a plain dict
    (``b1`` .. ``b6``, the fit's residual RMS per equation and bookkeeping); raises
    ValueError when fewer than 10 flights give a usable bounce.
    """
    pairs = rebound_pairs(trajectories, config, segment)
    if len(pairs) < 10:
        raise ValueError(f'trajectories: only {len(pairs)} usable bounces, need 10 or more')
    model: Dict[str, object] = {'format': REBOUND_MODEL_FORMAT}
    rms = {}
    for key, out_name, regs in REBOUND_EQUATIONS:
        rows, target = [], []
        for v_in, w_in, v_out, w_out in pairs:
            rows.append(rebound_regressors(v_in, w_in)[key])
            vr_out = to_paper_frame(v_out)
            target.append({'v_X_out': vr_out[0], 'v_Y_out': vr_out[1], 'v_Z_out': vr_out[2],
                           'w_x_out': w_out[0], 'w_y_out': w_out[1],
                           'w_z_out': w_out[2]}[out_name])
        a, y = np.array(rows), np.array(target)
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        model[key] = [float(x) for x in coef]
        rms[out_name] = float(np.sqrt(np.mean((a @ coef - y) ** 2)))
    model['equations'] = {key: f'{out} = [{", ".join(regs)}] . {key}'
                          for key, out, regs in REBOUND_EQUATIONS}
    model['residual_rms'] = rms
    model['frames'] = ('velocities in paper 002 {R}: X_r = -y, Y_r = x, Z_r = z of the '
                       'table frame [m/s]; spins in the ball frame {B} of the velocity '
                       'just before (in) / after (out) the bounce [rad/s]')
    model['ball'] = {'k_d': config.ball.k_d, 'k_m': config.ball.k_m}
    model['n_trajectories'] = len(trajectories)
    model['n_bounces'] = len(pairs)
    model['segment'] = segment
    return model
