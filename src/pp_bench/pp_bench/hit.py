"""`pp bench hit`: every predictor's hit in the hit volume (the `--hit-box` protocol of
`pp eval-predict`, pp_predict.evaluate_hit) on the simulated in-model and out-of-model
test sets and the shared real set, side by side, in one run.

The simulated sets are the benchmark's held-out seeds (2001 in model, 2101 out of model),
observed until the ball is behind x = -0.5 m (past the whole hit volume; the plane
protocol's sets stop at -0.2 m, inside it). The real set (where it lies beside the
checkout) is scored whole and per split: its development split (even trajectory ids)
chose every setting that the real set chose; the validation split (odd ids) did not.
Per protocol (10 and 30 observations, lead 150 and 200 ms) a table has one row per
predictor and, per set, the scored balls, failures, mean error, success within 37.5 mm,
hit rate and 95 % coverage; under it the out-of-model / in-model mean error and the
targets of the issue checked on the whole real set.
"""

import math
from typing import Dict, List, Optional, Sequence

from pp_bench.predict import cell as _cell
from pp_bringup.data_sets import dataset, real_set_path, real_split
from pp_common import seeds
from pp_common.trajectory_io import read_trajectories
from pp_physics.hit import HitBox, HitPolicy
from pp_predict.evaluate_hit import evaluate_hit
from pp_predict.registry import make_predictor, predictor_names

#: the sets' observation end [m]: behind the whole hit volume
END_X = -0.5
#: (name, observations, lead time [s]) of each protocol
PROTOCOLS = (('10 observations', 10, None), ('30 observations', 30, None),
             ('lead 150 ms', None, 0.15), ('lead 200 ms', None, 0.2))
#: the targets on the whole real set: protocol -> (best mean at most [mm], best success
#: at least, failed at most)
TARGETS = {'10 observations': (50.0, None, 0.03), '30 observations': (30.0, 0.75, None),
           'lead 150 ms': (12.0, 0.97, None), 'lead 200 ms': (18.0, 0.92, None)}
#: no shipped predictor more than 0.5 m off on more than this share of balls
CATASTROPHIC_SHARE = 0.01
#: the out-of-model mean error within this many times the in-model one
OUT_OF_MODEL_RATIO = 1.5
KEYS = ('n', 'skipped', 'failed_predictions', 'failure_detail', 'mean_error_mm',
        'median_error_mm', 'p95_error_mm', 'success_rate', 'share_over_500mm', 'hit_rate',
        'false_hit_rate', 'n_never_enters', 'covariance_coverage_95', 'covariance_n',
        'mean_lead_s', 'mean_observations_used', 'p50_step_latency_ms',
        'p99_step_latency_ms')


def hit_sets(n: int, real: bool = True) -> Dict[str, list]:
    """The sets scored: name -> trajectories."""
    sets = {'in-model': read_trajectories(dataset(n, seeds.PREDICT_TEST, end_x=END_X)),
            'out-of-model': read_trajectories(dataset(n, seeds.PREDICT_TEST_OUT_OF_MODEL,
                                                      truth='out-of-model', end_x=END_X))}
    path = real_set_path()
    if real and path.is_file():
        trs = read_trajectories(path)
        sets['real'] = trs
        sets['real development'] = real_split(trs, 'development')
        sets['real validation'] = real_split(trs, 'validation')
    return sets


def bench_hit(n: int = 300, names: Optional[Sequence[str]] = None,
              box: Optional[HitBox] = None, policy: Optional[HitPolicy] = None,
              progress=None) -> Dict[str, object]:
    """Every predictor (or ``names``) under every protocol on every set."""
    box, policy = box or HitBox(), policy or HitPolicy()
    names = list(names or predictor_names())
    sets = hit_sets(n)
    out: Dict[str, object] = {'hit_box': box.as_list(), 'hit_policy': policy.name,
                              'hit_height': policy.height, 'n_simulated': n,
                              'sets': {k: len(v) for k, v in sets.items()}, 'protocols': {}}
    for title, k, lead in PROTOCOLS:
        table: Dict[str, Dict[str, Dict[str, object]]] = {}
        for name in names:
            table[name] = {}
            for set_name, trs in sets.items():
                r = evaluate_hit(make_predictor(name), trs, box, policy, k, lead,
                                 step_latency=True)
                table[name][set_name] = {key: r[key] for key in KEYS}
            if progress:
                progress(f'{title}: {name}')
        out['protocols'][title] = table
    out['checks'] = checks(out)
    return out


def _best(rows: Dict[str, Dict[str, object]], set_name: str):
    """(name, figures) of the predictor with the lowest mean error on a set."""
    scored = [(r[set_name]['mean_error_mm'], name) for name, r in rows.items()
              if set_name in r and math.isfinite(r[set_name]['mean_error_mm'] or math.nan)]
    if not scored:
        return None, None
    _, name = min(scored)
    return name, rows[name][set_name]


def checks(res: Dict[str, object]) -> List[Dict[str, object]]:
    """The issue's targets, each with its measured figure and whether it is met."""
    out = []
    for title, rows in res['protocols'].items():
        mean_max, success_min, failed_max = TARGETS[title]
        name, best = _best(rows, 'real')
        if best is not None:
            out.append({'protocol': title, 'what': f'best mean on the real set (<= '
                        f'{mean_max:g} mm)', 'predictor': name,
                        'value': best['mean_error_mm'], 'met': best['mean_error_mm'] <= mean_max})
            if success_min is not None:
                top = max(rows, key=lambda k: rows[k]['real']['success_rate'] or 0.0)
                v = rows[top]['real']['success_rate']
                out.append({'protocol': title, 'what': f'best success within 37.5 mm on the '
                            f'real set (>= {success_min:.0%})', 'predictor': top,
                            'value': v, 'met': v >= success_min})
            if failed_max is not None:
                fails = {k: r['real']['failed_predictions'] / r['real']['n']
                         for k, r in rows.items() if r['real']['n']}
                top = min(fails, key=fails.get)
                out.append({'protocol': title, 'what': f'fewest failed on the real set '
                            f'(<= {failed_max:.0%})', 'predictor': top, 'value': fails[top],
                            'met': fails[top] <= failed_max})
        for set_name in ('real',):
            worst = max(((r[set_name]['share_over_500mm'] or 0.0, k) for k, r in rows.items()
                         if set_name in r), default=None)
            if worst is not None:
                out.append({'protocol': title, 'what': 'worst share over 0.5 m on the real '
                            f'set (<= {CATASTROPHIC_SHARE:.0%})', 'predictor': worst[1],
                            'value': worst[0], 'met': worst[0] <= CATASTROPHIC_SHARE})
        name, best_in = _best(rows, 'in-model')
        if best_in is not None:
            oom = rows[name]['out-of-model']['mean_error_mm']
            ratio = oom / best_in['mean_error_mm'] if best_in['mean_error_mm'] else math.nan
            out.append({'protocol': title, 'what': 'out-of-model / in-model mean of the best '
                        f'in-model predictor (<= {OUT_OF_MODEL_RATIO:g})', 'predictor': name,
                        'value': ratio, 'met': ratio <= OUT_OF_MODEL_RATIO})
    return out


def format_hit(res: Dict[str, object]) -> str:
    """The tables (one per protocol) and the checks, as Markdown."""
    sets = list(res['sets'])
    lines = [f"hit box {res['hit_box']} m, policy {res['hit_policy']} (height "
             f"{res['hit_height']:g} m); sets: " + ', '.join(
                 f'{k} {v}' for k, v in res['sets'].items()), '']
    for title, rows in res['protocols'].items():
        lines.append(f'{title}: n / failed / mean [mm] / success / hit rate / cov. 95 % per '
                     'set')
        lines.append('')
        lines.append('| predictor | ' + ' | '.join(sets) + ' |')
        lines.append('|---' * (len(sets) + 1) + '|')
        for name, r in rows.items():
            cells = []
            for s in sets:
                f = r[s]
                cells.append(f"{f['n']} / {f['failed_predictions']} / "
                             f"{_cell(f['mean_error_mm'], '{:.1f}')} / "
                             f"{_cell(f['success_rate'], '{:.1%}')} / "
                             f"{_cell(f['hit_rate'], '{:.1%}')} / "
                             f"{_cell(f['covariance_coverage_95'], '{:.1%}')}")
            lines.append(f'| {name} | ' + ' | '.join(cells) + ' |')
        lines.append('')
    lines.append('| protocol | target | predictor | measured | met |')
    lines.append('|---|---|---|---|---|')
    for c in res['checks']:
        v = c['value']
        shown = _cell(v, '{:.1f}') if 'mean' in c['what'] and 'share' not in c['what'] \
            and '/' not in c['what'] else _cell(v, '{:.3g}')
        lines.append(f"| {c['protocol']} | {c['what']} | {c['predictor']} | {shown} | "
                     f"{'yes' if c['met'] else 'no'} |")
    return '\n'.join(lines)
