"""Fit the strike error models of :mod:`pp_predict.physics.uncertainty` on validation flights.

For every flight with a reference (:func:`pp_predict.evaluate.find_reference`) each
polynomial predictor is called at several cuts, both protocols of ``pp eval-predict``: the
first K observations (``CUT_OBSERVATIONS``) and every observation up to S before the strike
(``CUT_LEAD_TIMES``). Each strike it gives is one sample: the window's regressors
(:func:`~pp_predict.physics.uncertainty.regressors`) and the y, z error against the
reference. Per predictor, phase and coordinate the coefficients are the Gaussian maximum
likelihood fit of ``var = X b`` with ``b >= 0`` (iteratively reweighted non-negative least
squares of the squared errors, the Gamma GLM whose score is the Gaussian one); ``rho`` is
the correlation of the normalised y and z errors; ``kappa`` scales the covariance so that
95 % of the samples lie inside their 95 % ellipse. Use validation seeds only (e.g. ``pp sim
generate --n 300 --seed 1500``), never the test seeds (2001 in model, 2101 out of model).

``python -m pp_predict.physics.uncertainty_fit --data FILE [--out FILE] [--strike-x X]``
writes the model (default ``<config>/models/physics_uncertainty.json``) with the data set's
seed and size and the validation coverage per phase.
"""

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from pp_common.trajectory_io import ObservedTrajectory, read_trajectories
from pp_predict.base import check_observations
from pp_predict.evaluate import CHI2_2D_95, find_reference, select_observations
from pp_predict.physics.base import bounce_lead
from pp_predict.physics.uncertainty import (AXES, default_uncertainty_model_path,
                                            MAX_CORRELATION, MIN_VARIANCE, PHASES,
                                            REGRESSORS, regressors, save_uncertainty_model,
                                            UNCERTAINTY_MODEL_FILE, UNCERTAINTY_MODEL_FORMAT,
                                            window_features)

#: the predictors that get a model (the EKF carries its own filter covariance)
FITTED_PREDICTORS = ('physics/paper000', 'physics/paper002', 'physics/paper003')
CUT_OBSERVATIONS = (5, 7, 10, 15, 20, 30, 40)
CUT_LEAD_TIMES = (0.1, 0.15, 0.2, 0.25, 0.3, 0.4)
#: samples after the recorded bounce of the cuts that fit the flight after it (the node
#: predicts at every new state)
CUT_AFTER_BOUNCE = (6, 9, 14)
COVERAGE = 0.95
IRLS_ITERATIONS = 15
MIN_SAMPLES = 20        #: fewest samples of a phase to fit it (else the other's copy)


def nnls(a: np.ndarray, b: np.ndarray, iterations: int = 200) -> np.ndarray:
    """min ||a x - b|| subject to x >= 0 (Lawson and Hanson's active-set method)."""
    m, n = a.shape
    x = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    for _ in range(iterations):
        grad = a.T @ (b - a @ x)
        if passive.all() or np.max(np.where(passive, -np.inf, grad)) <= 1e-12 * (
                1.0 + np.abs(grad).max()):
            break
        passive[int(np.argmax(np.where(passive, -np.inf, grad)))] = True
        while True:
            z = np.zeros(n)
            z[passive], *_ = np.linalg.lstsq(a[:, passive], b, rcond=None)
            if np.all(z[passive] > 0.0):
                x = z
                break
            neg = passive & (z <= 0.0)
            alpha = np.min(x[neg] / (x[neg] - z[neg]))
            x = x + alpha * (z - x)
            passive &= x > 1e-15
            x[~passive] = 0.0
    return x


def fit_variance(x: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Coefficients b >= 0 of ``E[e^2] = x b`` by Gaussian maximum likelihood (IRLS)."""
    scale = np.sqrt(np.mean(x * x, axis=0))
    scale[scale == 0.0] = 1.0
    xs = x / scale
    b = nnls(xs, e2)
    for _ in range(IRLS_ITERATIONS):
        f = np.maximum(xs @ b, MIN_VARIANCE)
        w = 1.0 / f
        b = nnls(xs * w[:, None], e2 * w)
    return b / scale


def collect(predictor, trajectories: Sequence[ObservedTrajectory], strike_x: float
            ) -> Dict[str, np.ndarray]:
    """Samples of ``predictor`` at every cut: regressors ``x`` (N, len(REGRESSORS)),
    ``post`` (N,), y-z errors ``e`` (N, 2) [m]."""
    rows: List[np.ndarray] = []
    post: List[bool] = []
    errs: List[np.ndarray] = []
    for traj in trajectories:
        ref = find_reference(traj, strike_x)
        if ref is None:
            continue
        ks = [select_observations(traj, ref, k, None)[0] for k in CUT_OBSERVATIONS]
        ks += [select_observations(traj, ref, None, s, predictor.min_observations)[0]
               for s in CUT_LEAD_TIMES]
        last = int(np.searchsorted(traj.t, ref.strike_t))    # samples before the strike
        ks += [ref.bounce_index + 1 + m for m in CUT_AFTER_BOUNCE
               if ref.bounce_index + 1 + m <= last]
        done = set()
        for k in ks:
            if not k or k in done:
                continue
            done.add(k)
            try:
                pred = predictor.predict(traj.t[:k], traj.p[:k], strike_x)
                t, p = check_observations(traj.t[:k], traj.p[:k], predictor.min_observations)
                ts, ps, _, bounced = predictor.window(t, p)
            except ValueError:
                continue
            if pred.strike is None:
                continue
            d = pred.strike.point - ref.strike_point
            rows.append(regressors(window_features(ts, ps, bounced), pred.strike.t,
                                   bounce_lead(pred)))
            post.append(bounced)
            errs.append(d[1:3])
    return {'x': np.array(rows).reshape(-1, len(REGRESSORS)), 'post': np.array(post, bool),
            'e': np.array(errs).reshape(-1, 2)}


def _mahalanobis2(e: np.ndarray, vy: np.ndarray, vz: np.ndarray, rho: float) -> np.ndarray:
    zy, zz = e[:, 0] / np.sqrt(vy), e[:, 1] / np.sqrt(vz)
    return (zy * zy - 2.0 * rho * zy * zz + zz * zz) / (1.0 - rho * rho)


def fit_phase(x: np.ndarray, e: np.ndarray) -> Dict[str, object]:
    """The model entry of one phase from its samples (see the module doc)."""
    out: Dict[str, object] = {}
    var = {}
    for i, axis in enumerate(AXES):
        b = fit_variance(x, e[:, i] ** 2)
        out[axis] = [float(v) for v in b]
        var[axis] = np.maximum(x @ b, MIN_VARIANCE)
    zy, zz = e[:, 0] / np.sqrt(var['y']), e[:, 1] / np.sqrt(var['z'])
    rho = float(np.clip(np.mean(zy * zz) / math.sqrt(np.mean(zy * zy) * np.mean(zz * zz)),
                        -MAX_CORRELATION, MAX_CORRELATION))
    d2 = _mahalanobis2(e, var['y'], var['z'], rho)
    out['rho'] = rho
    out['kappa'] = float(np.quantile(d2, COVERAGE) / CHI2_2D_95)
    out['n'] = int(len(e))
    return out


def fit_uncertainty(predictor, trajectories: Sequence[ObservedTrajectory],
                    strike_x: float) -> Dict[str, object]:
    """One predictor's model entry (both phases) fitted on ``trajectories``."""
    s = collect(predictor, trajectories, strike_x)
    entry: Dict[str, object] = {}
    for phase in PHASES:
        sel = s['post'] if phase == 'post' else ~s['post']
        if np.count_nonzero(sel) >= MIN_SAMPLES:
            entry[phase] = fit_phase(s['x'][sel], s['e'][sel])
    if not entry:
        raise ValueError(f'{predictor.name}: fewer than {MIN_SAMPLES} strikes to fit an '
                         f'uncertainty model on')
    for phase in PHASES:                # a phase without data borrows the other's model
        entry.setdefault(phase, dict(entry[PHASES[1] if phase == PHASES[0] else PHASES[0]],
                                     n=0))
    return entry


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m pp_predict.physics.uncertainty_fit``; returns the exit status."""
    from pp_predict.physics.registry import PHYSICS_PREDICTORS
    fit = argparse.ArgumentParser(prog='python -m pp_predict.physics.uncertainty_fit',
                                  description='fit the strike error models of the polynomial '
                                  'physics predictors on validation flights')
    fit.add_argument('--data', required=True,
                     help='validation trajectory CSV (pp sim generate, a validation seed)')
    fit.add_argument('--out', default=None,
                     help=f'model JSON (default <config>/models/{UNCERTAINTY_MODEL_FILE})')
    fit.add_argument('--strike-x', type=float, default=0.4, help='strike plane x [m]')
    fit.add_argument('--predictor', action='append', choices=FITTED_PREDICTORS,
                     help='fit only these (default: all three)')
    args = fit.parse_args(argv)
    data = Path(args.data)
    try:
        trajectories = read_trajectories(data)
    except (OSError, ValueError) as exc:
        print(f'--data {data}: {exc}', file=sys.stderr)
        return 2
    source: Dict[str, object] = {'file': data.name, 'n': len(trajectories)}  # no machine path
    meta = data.with_name(data.stem + '.meta.json')
    if meta.is_file():
        info = json.loads(meta.read_text())
        source.update({'seed': info.get('seed'), 'generator': 'pp sim generate'})
    model: Dict[str, object] = {
        'format': UNCERTAINTY_MODEL_FORMAT, 'regressors': list(REGRESSORS),
        'strike_x': args.strike_x, 'cut_observations': list(CUT_OBSERVATIONS),
        'cut_lead_times': list(CUT_LEAD_TIMES), 'source': source, 'predictors': {}}
    for name in args.predictor or FITTED_PREDICTORS:
        predictor = PHYSICS_PREDICTORS[name](uncertainty_model=False)
        try:
            entry = fit_uncertainty(predictor, trajectories, args.strike_x)
        except ValueError as exc:
            print(str(exc), file=sys.stderr)
            return 1
        model['predictors'][name] = entry
        print(f'{name}: ' + ', '.join(f'{ph} {entry[ph]["n"]} strikes, kappa '
                                      f'{entry[ph]["kappa"]:.2f}' for ph in PHASES))
    out = save_uncertainty_model(model, args.out or default_uncertainty_model_path())
    print(f'wrote {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
