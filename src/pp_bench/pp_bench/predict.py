"""`pp eval-predict` and `pp bench predict`: the predictors on one protocol, side by side."""

import json
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from pp_common import seeds
from pp_bringup.data_sets import dataset
from pp_common.jsonio import check_writable, plain
from pp_common.config import config_path
from pp_common.trajectory_io import ObservedTrajectory, read_trajectories
from pp_predict.base import check_strike_x
from pp_physics.hit import check_policy, DEFAULT_POLICY, HitBox, HitPolicy
from pp_predict.evaluate import check_protocol, duplicate_stamps, evaluate, find_reference
from pp_predict.evaluate_hit import evaluate_hit
from pp_predict.registry import make_predictor, predictor_names

COLUMNS = [('n', 'n', '{:d}'), ('skipped', 'skipped', '{:d}'),
           ('failed_predictions', 'failed', '{:d}'),
           ('mean_error_mm', 'mean [mm]', '{:.1f}'), ('sd_error_mm', 'SD [mm]', '{:.1f}'),
           ('median_error_mm', 'median [mm]', '{:.1f}'), ('p95_error_mm', 'p95 [mm]', '{:.1f}'),
           ('share_over_500mm', '>0.5 m', '{:.1%}'), ('success_rate', 'success', '{:.1%}'),
           ('covariance_coverage_95', 'cov. 95 %', '{:.1%}'),
           ('bounce_error_mm', 'bounce [mm]', '{:.1f}'),
           ('p50_latency_ms', 'p50 [ms]', '{:.3f}'), ('p99_latency_ms', 'p99 [ms]', '{:.3f}'),
           ('p99_step_latency_ms', 'step p99 [ms]', '{:.3f}'),
           ('training_time_s', 'training [s]', '{}')]
#: the figures' definitions, under every table
TABLE_NOTE = ('mean and SD over the successful predictions; a failed prediction counts as '
              'an infinite error in median, p95, >0.5 m and success; cov. 95 %: share of '
              'strikes inside the predicted 95 % y-z ellipse (- = no covariance); p50/p99: '
              "a fresh call on the flight's observations; step p99: the call at one new "
              "observation after a call on all but it (the predictor node's cost per state)")
#: the columns of the hit-volume protocol: the plane's, with the hit and false-hit rates
HIT_COLUMNS = (COLUMNS[:9] + [('hit_rate', 'hit rate', '{:.1%}'),
                              ('false_hit_rate', 'false hits', '{:.1%}')] + COLUMNS[9:])
#: the figures' definitions of the hit-volume protocol, under its tables
HIT_TABLE_NOTE = ('error: 3D distance between the predicted hit and the recorded ball at the '
                  'predicted hit time; mean and SD over the successful predictions; a failed '
                  'prediction (no hit for a ball whose recording has one, a hit time outside '
                  'the recording) counts as an infinite error in median, p95, >0.5 m and '
                  'success; hit rate: share of those balls with a predicted hit; false hits: '
                  'share of the balls that never enter the box with a predicted hit; cov. '
                  '95 %: share of hits inside the predicted 95 % ellipsoid (- = no '
                  'covariance); p50/p99 and step p99 as in the plane protocol, with the hit '
                  'choice')
#: bytes of a trajectory file looked at for a binary (NUL) byte before it is parsed
SNIFF_BYTES = 4096


def read_trajectory_file(path) -> List[ObservedTrajectory]:
    """The trajectories of a CSV file; FileNotFoundError/ValueError name the file's problem."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f'{path}: no such file')
    if not path.is_file():
        raise ValueError(f'{path}: not a file (expected a trajectory CSV)')
    with open(path, 'rb') as f:
        head = f.read(SNIFF_BYTES)
    if not head.strip():
        raise ValueError(f'{path}: empty file, expected a trajectory CSV (traj_id,t,x,y,z)')
    if b'\0' in head:
        raise ValueError(f'{path}: binary file, expected a trajectory CSV (traj_id,t,x,y,z)')
    try:
        trajectories = read_trajectories(path)
    except UnicodeDecodeError as exc:
        raise ValueError(f'{path}: not a text file (byte {exc.start} is not UTF-8), '
                         'expected a trajectory CSV') from exc
    if not trajectories:
        raise ValueError(f'{path}: no trajectories (only a header)')
    return trajectories


def stamp_report(trajectories: Sequence[ObservedTrajectory]) -> Dict[str, object]:
    """Trajectories with duplicate stamps (passed to the predictors as recorded)."""
    dup = {}
    for tr in trajectories:
        idx = duplicate_stamps(tr)
        if len(idx):
            dup[str(tr.traj_id)] = {'count': int(len(idx)), 'first_sample': int(idx[0]),
                                    'first_t': float(tr.t[idx[0]])}
    return {'trajectories': len(trajectories), 'samples': sum(len(t) for t in trajectories),
            'duplicate_stamps': dup}


def check_eval_arguments(names: Optional[Sequence[str]], use_all: bool = False,
                         observations: Optional[int] = None,
                         lead_time: Optional[float] = None, strike_x: float = 0.4,
                         json_path=None) -> Tuple[List[str], Optional[int], Optional[float]]:
    """(predictor names, observations, lead_time) of `pp eval-predict`, checked before any
    work; ValueError names the bad argument. No names and no ``use_all``: every predictor."""
    if names and use_all:
        raise ValueError('--predictor and --all are mutually exclusive')
    known = predictor_names()
    if names:
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ValueError(f'unknown predictor {unknown[0]!r}; known: {", ".join(known)}')
        names = list(dict.fromkeys(names))
    else:
        names = known
    observations, lead_time = check_protocol(observations, lead_time)
    check_strike_x(strike_x)
    if json_path is not None:
        check_writable(json_path, '--json')
    return names, observations, lead_time


def parse_hit_box(value: str) -> HitBox:
    """The hit box of ``--hit-box XMIN,XMAX,ZMIN,ZMAX`` [m] (y: the box default), or of
    ``default`` (the workspace box); ValueError names a bad value."""
    text = str(value).strip()
    if text.lower() == 'default':
        return HitBox()
    parts = text.split(',')
    try:
        v = [float(x) for x in parts]
    except ValueError:
        v = None
    if v is None or len(v) != 4:
        raise ValueError(f'--hit-box must be four numbers XMIN,XMAX,ZMIN,ZMAX [m] or '
                         f"'default', got {value!r}")
    if not all(math.isfinite(x) for x in v) or v[0] >= v[1] or v[2] >= v[3]:
        raise ValueError(f'--hit-box {value}: the numbers must be finite with XMIN < XMAX '
                         'and ZMIN < ZMAX')
    return HitBox((v[0], v[1]), HitBox().y_range, (v[2], v[3]))


def check_hit_arguments(hit_box: Optional[str], hit_policy: Optional[str],
                        strike_x_given: bool = False
                        ) -> Tuple[Optional[HitBox], Optional[HitPolicy]]:
    """(box, policy) of the hit-volume protocol of `pp eval-predict`, (None, None) for the
    plane protocol; ValueError names a bad or conflicting argument."""
    if hit_box is None:
        if hit_policy is not None:
            raise ValueError('--hit-policy needs --hit-box (the hit-volume protocol)')
        return None, None
    if strike_x_given:
        raise ValueError('--strike-x and --hit-box are mutually exclusive: choose the plane '
                         'or the hit-volume protocol')
    box = parse_hit_box(hit_box)
    return box, HitPolicy(check_policy(DEFAULT_POLICY if hit_policy is None else hit_policy))


def hit_title(box: HitBox, policy: HitPolicy) -> str:
    """The hit-volume protocol in words: the box and the policy."""
    (x0, x1), (y0, y1), (z0, z1) = box.x_range, box.y_range, box.z_range
    what = {'plane': f'plane x = {policy.plane_x:g} m',
            'rising': f'rising through z = {policy.height:g} m',
            'falling': f'falling through z = {policy.height:g} m'}.get(policy.name, '')
    return (f'hit box x [{x0:g}, {x1:g}] y [{y0:g}, {y1:g}] z [{z0:g}, {z1:g}] m, '
            f'policy {policy.name}' + (f' ({what})' if what else ''))


def eval_file(path, names: Sequence[str], observations: Optional[int] = None,
              strike_x: float = 0.4, lead_time: Optional[float] = None,
              trajectories: Optional[Sequence[ObservedTrajectory]] = None,
              hit_box: Optional[HitBox] = None, hit_policy: Optional[HitPolicy] = None
              ) -> Dict[str, Dict[str, object]]:
    """Evaluate each named predictor on a trajectory CSV (or on `trajectories` read from
    it) under one protocol (:mod:`pp_predict.evaluate`; with ``hit_box``, the hit-volume
    protocol of :mod:`pp_predict.evaluate_hit` by ``hit_policy``, default
    ``DEFAULT_POLICY``, instead of the strike plane); figures by predictor name."""
    if trajectories is None:
        trajectories = read_trajectory_file(path)
    out = {}
    for name in names:
        if hit_box is not None:
            res = evaluate_hit(make_predictor(name), trajectories, hit_box,
                               hit_policy or HitPolicy(), observations, lead_time,
                               step_latency=True)
        else:
            res = evaluate(make_predictor(name), trajectories, observations, strike_x,
                           lead_time, step_latency=True)
        res['training_time_s'] = training_time(name)
        out[name] = res
    return out


def eval_document(results: Dict[str, Dict[str, object]], path, strike_x: float,
                  observations: Optional[int], lead_time: Optional[float],
                  stamps: Optional[Dict[str, object]] = None,
                  hit_box: Optional[HitBox] = None, hit_policy: Optional[HitPolicy] = None
                  ) -> Dict[str, object]:
    """The `pp eval-predict --json` document: ``{"predictors": {NAME: figures}, ...}``,
    with null for an infinite or undefined figure (JSON has no infinity). With
    ``hit_box`` (the hit-volume protocol) it has ``hit_box`` [x_min, x_max, y_min, y_max,
    z_min, z_max] and ``hit_policy`` too (``strike_x``: the caller's, None but for the
    ``plane`` policy)."""
    protocol = ({'lead_time_s': lead_time} if lead_time is not None
                else {'observations': observations})
    doc = {'predictors': results, 'file': str(path), 'strike_x': strike_x,
           'protocol': protocol, 'input': stamps, 'figures': TABLE_NOTE}
    if hit_box is not None:
        policy = hit_policy or HitPolicy()
        doc.update(hit_box=hit_box.as_list(), hit_policy=policy.name,
                   figures=HIT_TABLE_NOTE)
    return plain(doc)


def protocol_title(observations: Optional[int], lead_time: Optional[float]) -> str:
    """'10 observations' or 'lead time 150 ms' (the protocol in words)."""
    if lead_time is not None:
        return f'lead time {lead_time * 1e3:g} ms'
    return f'{observations} observations'


def training_time(name: str) -> Optional[float]:
    """Training time recorded in the model metadata of a trained predictor, if any."""
    stem = {'physics/paper002': 'paper002_rebound'}.get(name, name.replace('/', '_'))
    for suffix in ('.json',):
        p = config_path(f'models/{stem}{suffix}')
        if p.exists():
            try:
                meta = json.loads(p.read_text())
            except ValueError:
                return None
            for d in (meta, meta.get('metadata', {})):
                for key in ('training_time_s', 'fit_time_s'):
                    if isinstance(d, dict) and key in d:
                        return float(d[key])
    return None


def cell(value, fmt: str) -> str:
    """A table cell: '-' for None or nan, 'inf', else ``fmt``."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '-'
    if isinstance(value, float) and math.isinf(value):
        return 'inf'
    return fmt.format(value)


def format_table(results: Dict[str, Dict[str, object]], title: str = '',
                 note: bool = True, hit: bool = False) -> str:
    """Markdown table of eval_file results, one row per predictor (figures' note below);
    ``hit``: the hit-volume protocol's columns and note."""
    columns = HIT_COLUMNS if hit else COLUMNS
    lines = [title, ''] if title else []
    lines.append('| predictor | ' + ' | '.join(h for _, h, _ in columns) + ' |')
    lines.append('|---' * (len(columns) + 1) + '|')
    for name, r in results.items():
        cells = [cell(r.get(key), fmt) for key, _, fmt in columns]
        lines.append(f'| {name} | ' + ' | '.join(cells) + ' |')
    if note:
        lines += ['', HIT_TABLE_NOTE if hit else TABLE_NOTE]
    return '\n'.join(lines)


def bench_predict(n_test: int = 300, test_seed: int = seeds.PREDICT_TEST,
                  names: Optional[List[str]] = None,
                  observations: Sequence[int] = (10, 30),
                  lead_times: Sequence[float] = (),
                  out_of_model_seed: Optional[int] = None,
                  out_dir: Optional[Path] = None) -> Dict[str, object]:
    """Every predictor on the same held-out simulated trajectories (test seeds 2000+;
    the shipped models are trained on seeds 1000+), per observation count and, where
    `lead_times` [s] are given, per lead time (``by_lead_time``, keyed by ms). Figures
    may be inf or nan: write the result with :func:`pp_common.jsonio.write_json` (null for those).

    With `out_of_model_seed` (2101 in `pp bench predict`) the same protocols run on as
    many out-of-model flights of that seed too (``out_of_model``: the same shape, and
    ``ratio_mean_error``: out-of-model over in-model mean error per protocol and
    predictor)."""
    names = names or predictor_names()
    res = _bench_set(n_test, test_seed, names, observations, lead_times, 'in-model', out_dir)
    if out_of_model_seed is not None:
        oom = _bench_set(n_test, out_of_model_seed, names, observations, lead_times,
                         'out-of-model', out_dir)
        oom['ratio_mean_error'] = {
            group: {k: {name: _ratio(oom[group][k][name], table[name]) for name in table}
                    for k, table in res[group].items()}
            for group in ('by_observations', 'by_lead_time') if group in res}
        res['out_of_model'] = oom
    return res


def _bench_set(n_test, seed, names, observations, lead_times, truth, out_dir):
    path = dataset(n_test, seed, out_dir, truth)
    trajectories = read_trajectory_file(path)
    res = {'test_file': str(path), 'n_test': n_test, 'test_seed': seed, 'truth': truth,
           'by_observations': {str(k): eval_file(path, names, k, trajectories=trajectories)
                               for k in observations}}
    if lead_times:
        res['by_lead_time'] = {f'{s * 1e3:g}': eval_file(path, names, lead_time=s,
                                                         trajectories=trajectories)
                               for s in lead_times}
    res['reference_check'] = reference_check(path, trajectories)
    return res


def reference_check(path, trajectories: Sequence[ObservedTrajectory],
                    strike_x: float = 0.4) -> Dict[str, object]:
    """How far the reference the protocol reads from the observations (outliers, gaps and
    noise included) lies from the true strike crossing of the data set's meta [mm]."""
    from pp_sim.flight_samples import load_meta
    truth = {t['traj_id']: t['strike'] for t in load_meta(path)['trajectories']}
    d = []
    for tr in trajectories:
        ref, true = find_reference(tr, strike_x), truth.get(tr.traj_id)
        if ref is not None and true is not None:
            d.append(math.hypot(ref.strike_point[1] - true['point'][1],
                                ref.strike_point[2] - true['point'][2]) * 1e3)
    if not d:
        return {'n': 0}
    d.sort()
    return {'n': len(d), 'mean_mm': sum(d) / len(d), 'p95_mm': d[int(0.95 * (len(d) - 1))],
            'max_mm': d[-1]}


def _ratio(out: Dict[str, object], inside: Dict[str, object]) -> float:
    a, b = out.get('mean_error_mm', math.nan), inside.get('mean_error_mm', math.nan)
    return a / b if math.isfinite(a) and math.isfinite(b) and b > 0 else math.nan


#: the figures of each set in the side-by-side table: (key, header, format)
COMPARE_COLUMNS = [('n', 'n', '{:d}'), ('failed_predictions', 'failed', '{:d}'),
                   ('mean_error_mm', 'mean [mm]', '{:.1f}'),
                   ('p95_error_mm', 'p95 [mm]', '{:.1f}'),
                   ('success_rate', 'success', '{:.1%}'),
                   ('covariance_coverage_95', 'cov. 95 %', '{:.1%}')]


def format_comparison(res: Dict[str, object], group: str, key: str) -> str:
    """Markdown table of one protocol, in-model and out-of-model side by side, with the
    ratio of the mean errors."""
    inside, oom = res[group][key], res['out_of_model'][group][key]
    ratio = res['out_of_model']['ratio_mean_error'][group][key]
    what = f'{key} observations' if group == 'by_observations' else f'lead time {key} ms'
    lines = [f'{what}: in model (seed {res["test_seed"]}) | out of model (seed '
             f'{res["out_of_model"]["test_seed"]}), {res["n_test"]} simulated flights each:',
             '', '| predictor | ' + ' | '.join(f'in {h}' for _, h, _ in COMPARE_COLUMNS)
             + ' | ' + ' | '.join(f'out {h}' for _, h, _ in COMPARE_COLUMNS)
             + ' | out/in mean |',
             '|---' * (2 * len(COMPARE_COLUMNS) + 2) + '|']
    for name in inside:
        cells = [cell(r.get(k), fmt) for r in (inside[name], oom[name])
                 for k, _, fmt in COMPARE_COLUMNS]
        lines.append(f'| {name} | ' + ' | '.join(cells) + f' | {cell(ratio[name], "{:.2f}")} |')
    return '\n'.join(lines)
