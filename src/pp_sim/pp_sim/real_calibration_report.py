"""The figures and tables of `pp sim calibrate-real`, from :mod:`pp_sim.real_calibration`.

:func:`calibrate_file` reads a trajectory CSV (and, when ``<stem>_index.csv`` with
``traj_id,source_file`` lies beside it, groups the flights by source file), fits every flight
and gathers per group and for all flights (group ``all``): flights used and skipped with the
reasons, C_D, the Magnus term across the flight, the fit residual along and across the
flight, the rebound (e, horizontal speed kept, the fitted (e, mu) of the contact model beside
reference settings, the linear rebound's leave-one-out residual) and what each rebound costs
at the strike plane. :func:`format_report` prints it as tables
(:func:`pp_common.jsonio.write_json` writes it as strict JSON), :func:`rebound_model` is
the linear rebound file (layout in :mod:`pp_sim.real_calibration`).
"""

import csv
import hashlib
import math
from collections import Counter
from dataclasses import asdict
from pathlib import Path
from typing import Dict, Sequence

import numpy as np

from pp_physics.params import BallParams
from pp_common.trajectory_io import ObservedTrajectory, read_trajectories
from pp_sim.real_calibration import (REFERENCE_CONTACTS, REGRESSORS, FitConfig, FlightFit,
                                     contact_residual, fit_contact_model, fit_flights,
                                     linear_rebound, regressors, rms_per_axis,
                                     strike_errors)


def _spread(values) -> Dict[str, float]:
    a = np.asarray(values, dtype=float)
    if not len(a):
        return {'median': math.nan, 'p5': math.nan, 'p95': math.nan}
    return {'median': float(np.median(a)), 'p5': float(np.percentile(a, 5)),
            'p95': float(np.percentile(a, 95))}


def _errors(err: np.ndarray) -> Dict[str, float]:
    e = 1e3 * err[~np.isnan(err)]
    if not len(e):
        return {'n': 0, 'failed': 0, 'mean_mm': math.nan, 'median_mm': math.nan,
                'p90_mm': math.nan}
    return {'n': int(len(e)), 'failed': int(np.sum(np.isinf(e))), 'mean_mm': float(np.mean(e)),
            'median_mm': float(np.median(e)), 'p90_mm': float(np.percentile(e, 90))}


def read_groups(path: Path) -> Dict[int, str]:
    """traj_id -> group (the source file's stem) from ``<stem>_index.csv`` beside `path`."""
    index = path.with_name(path.stem + '_index.csv')
    if not index.is_file():
        return {}
    with open(index, newline='') as f:
        rows = list(csv.DictReader(f))
    if not rows or not {'traj_id', 'source_file'} <= set(rows[0]):
        raise ValueError(f'{index}: expected the columns traj_id,source_file')
    try:
        return {int(r['traj_id']): Path(r['source_file']).stem for r in rows}
    except ValueError as exc:
        raise ValueError(f'{index}: traj_id must be integers') from exc


def calibrate(trajectories: Sequence[ObservedTrajectory], groups: Dict[int, str],
              cfg: FitConfig = FitConfig()) -> Dict:
    """Every figure of `pp sim calibrate-real`: per group and for all flights (key 'all')."""
    fits, skipped = fit_flights(trajectories, groups, cfg)
    return summarize(trajectories, groups, fits, skipped, cfg)


def summarize(trajectories: Sequence[ObservedTrajectory], groups: Dict[int, str],
              fits: Sequence[FlightFit], skipped: Sequence[Dict], cfg: FitConfig) -> Dict:
    """:func:`calibrate` from the result of :func:`pp_sim.real_calibration.fit_flights`."""
    by_id = {tr.traj_id: tr for tr in trajectories}
    names = sorted({groups.get(tr.traj_id, 'all') for tr in trajectories} - {'all'})
    config = {k: v for k, v in asdict(cfg).items() if k != 'ball'}
    config.update(nominal_c_d=cfg.ball.drag_coefficient, nominal_c_m=cfg.ball.magnus_coefficient)
    doc = {'flights': len(trajectories), 'used': len(fits), 'strike_x': cfg.strike_x,
           'config': config, 'skipped': list(skipped), 'groups': {}}
    radius = cfg.ball.radius
    lin = linear_rebound(fits, radius) if len(fits) >= 8 else None
    table = fit_contact_model(fits, cfg.ball) if len(fits) >= 3 else None
    v_out = np.array([f.v_out for f in fits]).reshape(-1, 3)
    modes = {'fitted v_out': v_out}             # the rebounds scored at the strike plane
    for ref, e, mu in (((('overall fit',) + tuple(table[k] for k in ('e', 'mu')),)
                        if table else ()) + REFERENCE_CONTACTS[:1]) if fits else ():
        modes[f'contact model ({ref}: e {e}, mu {mu})'] = (
            contact_residual(fits, e, mu, cfg.ball)[0] + v_out)
    if lin is not None:
        modes['linear rebound (leave-one-out)'] = lin['loo']
    strike = {m: strike_errors(fits, by_id, v, cfg) for m, v in modes.items()} if fits else {}
    for name in names + ['all']:
        idx = [i for i, f in enumerate(fits) if name in ('all', f.group)]
        sel = [fits[i] for i in idx]
        n_all = sum(1 for tr in trajectories if name in ('all', groups.get(tr.traj_id, 'all')))
        why = Counter(s['reason'].split(':')[0] for s in skipped if name in ('all', s['group']))
        fig = {'flights': n_all, 'used': len(sel), 'skipped': dict(why)}
        doc['groups'][name] = fig
        if not sel:
            continue
        along = np.concatenate([f.along for f in sel])
        across = np.concatenate([f.across for f in sel])
        v_in = np.array([f.v_in for f in sel])
        v_out = np.array([f.v_out for f in sel])
        fig.update({
            'c_d': _spread([f.c_d for f in sel]),
            'magnus_perp_per_s': _spread([f.magnus_perp for f in sel]),
            'spin_at_nominal_cm_rad_s': _spread([np.linalg.norm(f.spin) for f in sel]),
            'residual_along_mm': float(1e3 * np.sqrt(np.mean(along ** 2))),
            'residual_across_mm': float(1e3 * np.sqrt(np.mean(across ** 2))),
            'restitution': _spread(-v_out[:, 2] / v_in[:, 2]),
            'horizontal_kept': _spread(np.hypot(*v_out[:, :2].T) / np.hypot(*v_in[:, :2].T)),
            'contact_fit': (table if name == 'all' else
                            fit_contact_model(sel, cfg.ball) if len(sel) >= 3 else None),
            'contact_references': [
                {'name': ref, 'e': e, 'mu': mu,
                 'residual_rms': rms_per_axis(contact_residual(sel, e, mu, cfg.ball)[0])}
                for ref, e, mu in REFERENCE_CONTACTS]})
        if lin is not None:
            fig['linear_rebound_loo_rms'] = rms_per_axis(lin['loo'][idx] - v_out)
        fig['strike'] = {m: _errors(err[idx]) for m, err in strike.items()}
    if lin is not None:
        x = regressors(fits, radius)
        doc['linear_rebound'] = {'regressors': list(REGRESSORS),
                                 'coef': lin['coef'].tolist(),
                                 'residual_rms': lin['residual_rms'], 'n': len(fits),
                                 'regressor_min': x.min(axis=0).tolist(),
                                 'regressor_max': x.max(axis=0).tolist()}
    return doc


def calibrate_file(path, cfg: FitConfig = FitConfig()) -> Dict:
    """:func:`calibrate` on a trajectory CSV, with groups from its index CSV if there is one."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f'{path}: no such file')
    trajectories = read_trajectories(path)
    if not trajectories:
        raise ValueError(f'{path}: no flights in the file')
    doc = calibrate(trajectories, read_groups(path), cfg)
    doc['file'] = str(path)
    doc['sha256'] = hashlib.sha256(path.read_bytes()).hexdigest()
    return doc


def rebound_model(doc: Dict, radius: float = BallParams().radius) -> Dict:
    """The linear rebound file of the module docstring from a :func:`calibrate_file` result."""
    if 'linear_rebound' not in doc:
        raise ValueError(f'{doc.get("file")}: fewer than 8 usable flights, no linear rebound')
    lin = doc['linear_rebound']
    return {'regressors': lin['regressors'], 'coef': lin['coef'],
            'residual_rms': lin['residual_rms'], 'n': lin['n'], 'source': doc.get('sha256'),
            'regressor_min': lin['regressor_min'], 'regressor_max': lin['regressor_max'],
            'radius': radius, 'units': 'm/s (r w in m/s)',
            'spin': 'w = m_perp / k_m at the nominal C_M; m = k_m w fitted before the bounce, '
                    'its component along the launch velocity removed'}


def _f(x, fmt='.3f') -> str:
    return '-' if x is None or not math.isfinite(x) else format(x, fmt)


def _triple(v, fmt='.2f') -> str:
    return '-' if v is None else ', '.join(_f(x, fmt) for x in v)


def format_report(doc: Dict) -> str:
    """The figures of :func:`calibrate_file` as Markdown tables."""
    groups = doc['groups']
    used = {k: g for k, g in groups.items() if g['used']}
    out = [f"{doc.get('file', 'flights')}: {doc['used']} of {doc['flights']} flights fitted",
           '', '| group | flights | used | skipped (why) |', '|---|---|---|---|']
    for name, g in groups.items():
        why = '; '.join(f'{n} {k}' for k, n in sorted(g['skipped'].items())) or '-'
        out.append(f"| {name} | {g['flights']} | {g['used']} | {why} |")
    out += ['', 'Before the bounce: drag, lift (C_M not identified: |k_m w_perp| and the spin '
            'it means at the nominal C_M), fit residual', '',
            '| group | C_D median | C_D p5-p95 | k_m w_perp [1/s] median (p5-p95) | '
            'spin at nominal C_M [rad/s] | residual along [mm] | across [mm] |',
            '|---|---|---|---|---|---|---|']
    for name, g in used.items():
        c, m, w = g['c_d'], g['magnus_perp_per_s'], g['spin_at_nominal_cm_rad_s']
        out.append(f"| {name} | {_f(c['median'])} | {_f(c['p5'])}-{_f(c['p95'])} | "
                   f"{_f(m['median'])} ({_f(m['p5'])}-{_f(m['p95'])}) | {_f(w['median'], '.0f')} "
                   f"({_f(w['p5'], '.0f')}-{_f(w['p95'], '.0f')}) | "
                   f"{_f(g['residual_along_mm'], '.2f')} | {_f(g['residual_across_mm'], '.2f')} |")
    refs = ' | '.join(f'at {n} ({e:.2f}, {mu:.2f})' for n, e, mu in REFERENCE_CONTACTS)
    out += ['', 'Rebound: measured e and horizontal speed kept; the contact model '
            '(pp_physics.contacts.table_rebound) fitted, its v_out residual RMS x, y, z [m/s] '
            'beside reference settings and the linear rebound (leave-one-out)', '',
            '| group | e median (p5-p95) | kept median (p5-p95) | fitted e | fitted mu (range) | '
            f'sliding | at the fit | {refs} | linear LOO |',
            '|' + '---|' * (8 + len(REFERENCE_CONTACTS))]
    for name, g in used.items():
        e, k, fit = g['restitution'], g['horizontal_kept'], g['contact_fit'] or {}
        mr = fit.get('mu_range')
        cells = [f"{_f(e['median'])} ({_f(e['p5'])}-{_f(e['p95'])})",
                 f"{_f(k['median'])} ({_f(k['p5'])}-{_f(k['p95'])})", _f(fit.get('e')),
                 f"{_f(fit.get('mu'))} ({_f(mr[0], '.2f')}-{_f(mr[1], '.2f')})" if mr else '-',
                 _f(fit.get('sliding_share'), '.0%'), _triple(fit.get('residual_rms'))]
        cells += [_triple(r['residual_rms']) for r in g['contact_references']]
        cells.append(_triple(g.get('linear_rebound_loo_rms')))
        out.append(f'| {name} | ' + ' | '.join(cells) + ' |')
    out += ['', f"At the strike plane x = {doc['strike_x']} m: |(y, z)| error of the flight "
            'from the contact (fitted drag and lift after the bounce) with the v_out of each '
            'rebound, against the recorded crossing', '',
            '| group | rebound | n | failed | mean [mm] | median [mm] | p90 [mm] |',
            '|---|---|---|---|---|---|---|']
    for name, g in used.items():
        for mode, s in g['strike'].items():
            out.append(f"| {name} | {mode} | {s['n']} | {s['failed']} | "
                       f"{_f(s['mean_mm'], '.1f')} | {_f(s['median_mm'], '.1f')} | "
                       f"{_f(s['p90_mm'], '.1f')} |")
    return '\n'.join(out)
