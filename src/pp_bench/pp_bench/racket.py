"""`pp bench racket`: the racket planners on paper 004's landing protocol, side by side.

Incoming balls come from the simulated launcher (pp_sim.launcher: per-ball randomized drag,
Magnus, restitution and friction, with the C_D, e and mu spreads calibrated on real flights,
`pp sim calibrate-real`) in four spin classes (topspin, backspin, nospin,
sidespin); each is hit where its true flight crosses the strike plane x = 0.4 m after its
bounce (paper 004's hit plane). For every target of a layout (paper 004's 3x3 grid of the
opponent's half, or the 6-target layout) the same `balls_per_target` incoming balls (a
quarter per spin class) are planned by each planner and executed by the simulator's
referee (pp_sim.referee.judge_strike: the racket at the plan's pose and velocity at the
hit time, paper 003's impact with racket coefficients drawn per ball around the nominal
ones the planners assume, then the ball's own flight). Two feeds:

* ``true``: the planner gets the true incoming state at the hit (hit point, velocity, spin
  and vertical acceleration);
* ``predicted``: the end-to-end case: noisy observations of the incoming flight (169 Hz,
  3 mm / 1 mm, as `pp sim generate`) up to the moment the goal must be sent (the hit time
  minus the lead time) go to a predictor (`physics/ekf` by default), whose strike-plane
  crossing is the planner's request, made exactly as the planner node makes it from the
  published PredictedTrajectory (pp_racket.adapters.strike_request with the node's
  default ``spin_source`` auto: hit point, time and velocity, the vertical acceleration
  that the predicted velocities imply, and the prediction's own spin at the strike when it
  gives one, else the spin the predicted velocities imply); the racket then goes to that
  predicted point at that time;
* ``predicted_spin_estimate``: the same balls, observations and rackets as ``predicted``,
  the spin always the one the predicted velocities imply (``spin_source`` estimate).

The predicted feeds take the prediction's hit the way the predictor node chooses it by
default (pp_predict.hit.HitChooser: the first point rising through 0.2 m in the hit
volume, pp_physics.hit); ``predicted_plane`` is ``predicted`` with the hit at the strike
plane x = 0.4 m (the choice before the hit volume). The observations end the lead time
before the ball's plane crossing in every predicted feed.

``playable`` (every serve of the calibrated launcher, deep bounces included, `--serves`):
how many balls the robot could play with a fixed strike plane (the truth crosses it after
the bounce) and with the hit volume (the truth enters it after the bounce), and how many
got a predicted hit from the observations up to the lead time before the reference hit
(the plane's crossing, or the volume's hit).

Each predicted feed's rows say how many requests took their spin from each source
(``spin_used``).

A ball counts as landed when its return first touches the opponent's half; the landing
error is the distance in the table plane from the target. Balls that do not land there
(net, out, missed by the racket, no plan) count against every success rate and the
returned rate, and are left out of the error statistics, which the table says with `n`
landed.

Beside the grid, ``paper_protocol``: cascade_paper and lwr on paper 004's own test protocol
(strikes of the strike data test set aimed at their own recorded landings), with the
paper's figures, and ``ablation``, paper 004's Part ablation on the same strikes (both
skipped with ``--no-ablation``).
"""

import math
import time
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_bringup.strike_balls import (execute, IncomingBall, incoming_balls, node_request,
                                     predict_hit, predicted_request, SPIN_CLASSES, STRIKE_X,
                                     true_request, truth_hit)
from pp_common import seeds
from pp_physics.hit import HitBox, HitPolicy, POLICY_PLANE
from pp_physics.params import RacketParams
from pp_predict.hit import HitChooser
from pp_racket.adapters import SPIN_AUTO, SPIN_ESTIMATE, SPIN_USED
from pp_racket.base import NoSolution, PlannerConfig
from pp_racket.registry import make_planner
from pp_sim.referee import OUTCOME_RETURNED

BLOCKS_CM = (40, 30, 20)


#: paper 004 §3.4: centres of the 3x3 grid of the opponent's half (x in [1.37, 2.74],
#: |y| <= 0.7625), numbered row by row from the net, robot's left first
GRID9 = tuple((x, y) for x in (1.5983, 2.0550, 2.5117) for y in (0.5083, 0.0, -0.5083))
#: paper 004 §3.5's six equal squares of the part of the opponent's half its cameras saw;
#: it gives no coordinates, so this layout is ours: x in [1.37, 2.20] in two rows, three
#: columns across the table
GRID6 = tuple((x, y) for x in (1.5775, 1.9925) for y in (0.5083, 0.0, -0.5083))
LAYOUTS = {'grid9': GRID9, 'grid6': GRID6}

#: the benchmark's rows: label -> (registry name, speed mode)
VARIANTS = {
    'physics': ('physics', 'fixed'),
    'physics_free': ('physics', 'free'),
    'cascade': ('cascade', 'free'),              # distilled from physics_free
    'cascade_paper': ('cascade_paper', 'fixed'),  # paper 004's, a_iz as the spin
    'cascade_free': ('cascade_paper', 'free'),
    'cascade_spin': ('cascade_spin', 'fixed'),
    'lwr': ('lwr', 'fixed'),
}
#: paper 004's own figures on its own test protocol (Table III: landing error [mm])
PAPER_FIGURES_MM = {'cascade_paper': 52.2, 'lwr': 285.2}
#: the feeds: 'true', 'predicted' and 'predicted_spin_estimate' as above;
#: 'true_nominal_racket' is 'true' with the racket the planners assume (no per-ball draw):
#: the in-model figure beside the others
FEEDS = ('true', 'predicted', 'predicted_plane', 'true_nominal_racket',
         'predicted_spin_estimate')
#: the feeds run when none are named
DEFAULT_FEEDS = ('true', 'predicted', 'predicted_plane', 'true_nominal_racket')
#: the predicted feeds -> the planner node's spin_source they use
PREDICTED_FEEDS = {'predicted': SPIN_AUTO, 'predicted_plane': SPIN_AUTO,
                   'predicted_spin_estimate': SPIN_ESTIMATE}


def feed_chooser(feed: str) -> HitChooser:
    """How a predicted feed's hit is chosen: the node's default, or the plane."""
    if feed == 'predicted_plane':
        return HitChooser(policy=HitPolicy(POLICY_PLANE, plane_x=STRIKE_X))
    return HitChooser()


def racket_for(rng: np.random.Generator, nominal: RacketParams) -> RacketParams:
    """The coefficients of the simulated racket for one ball (the planners know `nominal`)."""
    from pp_physics.randomize import sample_racket
    return sample_racket(rng, nominal)


@dataclass
class Shot:
    """One planned and executed ball."""

    target_index: int
    spin_class: str
    landed: bool
    returned: bool
    dx: float = math.nan
    dy: float = math.nan
    plan_ms: float = math.nan
    spin: str = ''          #: the spin source of a predicted request (SPIN_USED)
    apex: float = math.nan  #: the planned return's apex above the table [m] (RacketPlan)

    @property
    def error(self) -> float:
        return math.hypot(self.dx, self.dy)


def run_planner(planner, balls: Sequence[IncomingBall], targets: Sequence[Tuple[float, float]],
                feed: str, seed: int, predictor=None, lead_time: float = 0.1,
                nominal: RacketParams = RacketParams()) -> List[Shot]:
    """Plan and execute every ball against every target (`nominal`: the planner's racket)."""
    shots = []
    for ti, (tx, ty) in enumerate(targets):
        target = np.array([tx, ty, 0.0])
        rng = np.random.default_rng([seed, ti])
        for ball in balls:
            racket = nominal if feed == 'true_nominal_racket' else racket_for(rng, nominal)
            if feed in PREDICTED_FEEDS:
                req, spin = predicted_request(ball, target, predictor, lead_time, rng,
                                              PREDICTED_FEEDS[feed], feed_chooser(feed))
            else:
                req, spin = true_request(ball, target), ''
            if req is None:
                shots.append(Shot(ti, ball.spin_class, False, False))
                continue
            t0 = time.perf_counter()
            try:
                plan = planner.plan(req)
            except NoSolution:
                shots.append(Shot(ti, ball.spin_class, False, False,
                                  plan_ms=(time.perf_counter() - t0) * 1e3, spin=spin))
                continue
            ms = (time.perf_counter() - t0) * 1e3
            v = execute(ball, req, plan, target, racket)
            landed = v.outcome == OUTCOME_RETURNED and v.landing_point is not None
            shot = Shot(ti, ball.spin_class, landed, landed, plan_ms=ms, spin=spin,
                        apex=float(plan.apex_height))
            if landed:
                shot.dx = float(v.landing_point[0] - tx)
                shot.dy = float(v.landing_point[1] - ty)
            shots.append(shot)
    return shots


def _success(shots: Sequence[Shot], block_cm: int) -> float:
    if not shots:
        return math.nan
    half = block_cm / 200.0
    return sum(1 for s in shots if s.landed and abs(s.dx) <= half and abs(s.dy) <= half) \
        / len(shots)


def summarize(shots: Sequence[Shot], n_targets: int, parameters: int) -> Dict[str, object]:
    """The figures of one planner and feed (rates as fractions)."""
    err = np.array([s.error for s in shots if s.landed]) * 1e3
    ms = np.array([s.plan_ms for s in shots if math.isfinite(s.plan_ms)])
    apex = np.array([s.apex for s in shots if math.isfinite(s.apex)])
    out: Dict[str, object] = {
        'n': len(shots), 'n_landed': int(len(err)),
        'mean_error_mm': float(err.mean()) if len(err) else math.nan,
        'sd_error_mm': float(err.std()) if len(err) else math.nan,
        'p95_error_mm': float(np.percentile(err, 95)) if len(err) else math.nan,
        'returned_rate': sum(s.returned for s in shots) / max(1, len(shots)),
        'p50_plan_ms': float(np.percentile(ms, 50)) if len(ms) else math.nan,
        'p99_plan_ms': float(np.percentile(ms, 99)) if len(ms) else math.nan,
        'parameters': int(parameters),
        # the planned returns' apex, ball centre above the table (nan: the planner gives none)
        'apex_height_m': {q: float(np.percentile(apex, int(q[1:]))) if len(apex) else math.nan
                          for q in ('p50', 'p95')},
    }
    for b in BLOCKS_CM:
        out[f'success_{b}cm'] = _success(shots, b)
    if any(s.spin for s in shots):      # a predicted feed: where the requests' spin came from
        out['spin_used'] = {u: sum(s.spin == u for s in shots) for u in SPIN_USED}
    per_target = [_success([s for s in shots if s.target_index == i], 40)
                  for i in range(n_targets)]
    out['worst_target_success_40cm'] = float(min(per_target)) if per_target else math.nan
    out['by_target'] = [{
        'target': i, 'success_40cm': per_target[i],
        'mean_error_mm': _mean_error([s for s in shots if s.target_index == i])}
        for i in range(n_targets)]
    out['by_spin'] = {c: {'success_40cm': _success([s for s in shots if s.spin_class == c], 40),
                          'mean_error_mm': _mean_error([s for s in shots
                                                        if s.spin_class == c])}
                      for c in SPIN_CLASSES}
    return out


def _mean_error(shots: Sequence[Shot]) -> float:
    err = [s.error for s in shots if s.landed]
    return float(np.mean(err) * 1e3) if err else math.nan


def planner_config(speed_mode: str = 'fixed') -> PlannerConfig:
    """The robot the benchmark plans for: PlannerConfig's defaults (fixed mode: 1.5 m/s
    along +x), in `speed_mode`."""
    return PlannerConfig(speed_mode=speed_mode)


def bench_racket(balls_per_target: int = 100, layout: str = 'grid9',
                 seed: int = seeds.RACKET_BENCH,
                 names: Optional[Sequence[str]] = None, predictor_name: str = 'physics/ekf',
                 lead_time: float = 0.1, feeds: Sequence[str] = DEFAULT_FEEDS,
                 ablation: bool = True, progress=None, serves: int = 400
                 ) -> Dict[str, object]:
    """Every planner (or `names`) on the feeds, and the playable balls of ``serves``
    serves (0: not counted); the figures as a JSON-ready dict."""
    from pp_predict.registry import make_predictor

    if layout not in LAYOUTS:
        raise ValueError(f'layout {layout!r} is not one of {sorted(LAYOUTS)}')
    if balls_per_target < len(SPIN_CLASSES):
        raise ValueError(f'balls per target must be >= {len(SPIN_CLASSES)} (one per spin '
                         f'class), got {balls_per_target}')
    targets = LAYOUTS[layout]
    balls = incoming_balls(balls_per_target // len(SPIN_CLASSES), seed)
    names = list(names or VARIANTS)
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise ValueError(f'unknown planner(s) {unknown}; known: {list(VARIANTS)}')
    bad_feeds = [f for f in feeds if f not in FEEDS]
    if bad_feeds:
        raise ValueError(f'unknown feed(s) {bad_feeds}; known: {list(FEEDS)}')
    predictor = make_predictor(predictor_name)
    result: Dict[str, object] = {
        'layout': layout, 'targets': [list(t) for t in targets], 'seed': seed,
        'balls_per_target': len(balls), 'strike_x': STRIKE_X, 'lead_time_s': lead_time,
        'predictor': predictor_name, 'by_feed': {}}
    for feed in feeds:
        rows = {}
        for name in names:
            registered, mode = VARIANTS[name]
            planner = make_planner(registered, planner_config(mode))
            if progress:
                progress(f'{feed}: {name}')
            shots = run_planner(planner, balls, targets, feed, seed, predictor, lead_time,
                                planner_config(mode).racket)
            rows[name] = summarize(shots, len(targets), planner.parameter_count())
        result['by_feed'][feed] = rows
    if serves:
        if progress:
            progress(f'playable: {serves} serves')
        result['playable'] = playable(serves, seed, predictor, lead_time)
    if ablation:
        result['ablation'] = bench_ablation(progress=progress)
        result['paper_protocol'] = paper_protocol(result['ablation'])
    return result


@dataclass
class _Ball:
    """A serve as :func:`pp_bringup.strike_balls.execute` reads it."""

    serve: object

    @property
    def trajectory(self):
        return self.serve.trajectory


def playable(n_serves: int, seed: int, predictor, lead_time: float) -> Dict[str, object]:
    """Of ``n_serves`` serves of the calibrated launcher (all spin classes, any bounce):
    how many the truth makes playable with the strike plane x = STRIKE_X and with the hit
    volume (the default box and policy), and how many of those got a predicted hit from
    the observations up to ``lead_time`` before the reference hit."""
    from pp_physics.hit import position_at
    from pp_sim.dataset import ObservationConfig, observe
    from pp_sim.launcher import Launcher, LauncherConfig
    launcher = Launcher(LauncherConfig(), seed=seed * 10 + 9)
    rng = np.random.default_rng([seed, 99])
    ways = {'plane': (HitBox(), HitPolicy(POLICY_PLANE, plane_x=STRIKE_X)),
            'volume': (HitBox(), HitPolicy())}
    counts = {w: {'truth': 0, 'predicted': 0, 'within_75mm': 0, 'returned': 0} for w in ways}
    config = planner_config('free')
    planner = make_planner('physics', config)
    target = np.array([GRID9[4][0], GRID9[4][1], 0.0])
    served = 0
    while served < n_serves:
        try:
            serve = launcher.serve()
        except RuntimeError:
            continue
        served += 1
        times, pts = observe(serve.trajectory, ObservationConfig(), rng)
        for way, (box, policy) in ways.items():
            ref = truth_hit(serve.trajectory, box, policy)
            if ref is None:
                continue
            counts[way]['truth'] += 1
            keep = times <= ref.t - lead_time
            if keep.sum() < 10:
                continue
            pred = predict_hit(predictor, times[keep], pts[keep], HitChooser(box, policy))
            if pred is None or pred.strike is None:
                continue
            counts[way]['predicted'] += 1
            if pred.strike.t <= serve.trajectory.t[-1]:
                true = position_at(serve.trajectory.t, serve.trajectory.p, pred.strike.t)
                if true is not None and np.linalg.norm(true - pred.strike.point) <= 0.075:
                    counts[way]['within_75mm'] += 1
            # the free-speed physics planner's return to the grid's centre, executed
            req, _ = node_request(pred, target, lead_time, SPIN_AUTO, HitChooser(box, policy))
            if req is None:
                continue
            try:
                plan = planner.plan(req)
            except NoSolution:
                continue
            v = execute(_Ball(serve), req, plan, target, config.racket)
            counts[way]['returned'] += v.outcome == OUTCOME_RETURNED
    return {'serves': served, 'lead_time_s': lead_time, 'by_hit': counts,
            'note': 'truth: the true flight has the hit after its bounce; predicted: the '
                    'prediction at the lead time before it has a hit; within_75mm: the '
                    'predicted hit point within 75 mm of the ball at the predicted time; '
                    'returned: the racket of the free-speed physics planner, aimed at the '
                    'grid centre, returned the ball onto the half of the opponent'}


#: the learned planners' test set: strike data seed 3002 (training 3000, validation 3001)


def bench_ablation(n_per_cell: int = 100, progress=None) -> Dict[str, object]:
    """Paper 004's ablation on the strike data test set (fixed racket speed): each sample
    aimed at its own landing, Parts replaced by the sample's truth (bit 0) or learned (1),
    executed with the nominal racket as the data were made. The set is generated into
    build/data/ when missing."""
    from pp_bringup.data_sets import strike_data
    from pp_racket import cascade, cascade_train, lwr
    from pp_racket.strike_data import load
    from pp_common.config import find_config_file

    path = strike_data('fixed', seeds.RACKET_TEST, n_per_cell, progress)
    ds = load(path)
    out: Dict[str, object] = {'test_file': path.name, 'test_seed': seeds.RACKET_TEST, 'n': len(ds),
                              'rows': {}}
    for name, module, trainer, bits in (
            ('cascade_paper', cascade, cascade_train, cascade_train.ABLATION),
            ('cascade_spin', cascade, cascade_train, cascade_train.ABLATION),
            ('lwr', lwr, lwr, lwr.ABLATION)):
        if progress:
            progress(f'ablation: {name}')
        model = module.load_model(find_config_file(f'models/{name}.npz'))
        out['rows'][name] = trainer.landing_ablation(model, ds, bits)
    return out


def paper_protocol(ab: Dict[str, object]) -> Dict[str, object]:
    """Paper 004's own test protocol (test strikes aimed at their own recorded landings,
    where a solution exists by construction) for cascade_paper and lwr, every Part
    learned, beside the paper's figures."""
    out: Dict[str, object] = {'test_file': ab['test_file'], 'test_seed': ab['test_seed'],
                              'n': ab['n'], 'rows': {}}
    for name in ('cascade_paper', 'lwr'):
        rows = ab['rows'][name]
        full = rows['1111' if name.startswith('cascade') else '111']
        out['rows'][name] = {'mean_error_mm': full['mean_mm'], 'sd_error_mm': full['sd_mm'],
                             'p95_error_mm': full.get('p95_mm', math.nan),
                             'landed': full['landed'],
                             'paper_mean_error_mm': PAPER_FIGURES_MM[name]}
    return out


def format_paper_protocol(pp: Dict[str, object]) -> str:
    """The paper-protocol figures as a Markdown table."""
    lines = [f"Paper 004's own protocol (strike test set seed {pp['test_seed']}, {pp['n']} "
             'strikes, each aimed at its own recorded landing, nominal racket):', '',
             '| planner | mean [mm] | SD [mm] | p95 [mm] | landed | paper 004 mean [mm] |',
             '|---|---|---|---|---|---|']
    for name, r in pp['rows'].items():
        lines.append(f'| {name} | {r["mean_error_mm"]:.1f} | {r["sd_error_mm"]:.1f} | '
                     f'{r["p95_error_mm"]:.1f} | {r["landed"] * 100:.1f}% | '
                     f'{r["paper_mean_error_mm"]:.1f} |')
    return '\n'.join(lines)


def format_ablation_table(ab: Dict[str, object]) -> str:
    """The ablation as a Markdown table."""
    lines = [f'Ablation on the strike test set (seed {ab["test_seed"]}, {ab["n"]} samples, '
             'each aimed at its own landing, nominal racket): mean [mm] (SD) and share landed '
             "per Part bits (1 = learned, 0 = truth), paper 004's order Part 1..4 (LWR: "
             'its Parts 1..3):', '',
             '| planner | bits | mean [mm] | SD [mm] | p95 [mm] | landed |',
             '|---|---|---|---|---|---|']
    for name, rows in ab['rows'].items():
        for bits, r in rows.items():
            lines.append(f'| {name} | {bits} | {r["mean_mm"]:.1f} | {r["sd_mm"]:.1f} | '
                         f'{r.get("p95_mm", math.nan):.1f} | {r["landed"] * 100:.1f}% |')
    return '\n'.join(lines)


def format_playable(pl: Dict[str, object]) -> str:
    """The playable balls, plane against volume, in Markdown."""
    n = pl['serves']
    lines = [f"playable balls of {n} serves (predicted: {pl['lead_time_s']:g} s before the "
             'reference hit; returned: physics_free aimed at the grid centre):', '',
             '| hit | truth playable | predicted hit | within 75 mm | returned |',
             '|---|---|---|---|---|']
    for way, c in pl['by_hit'].items():
        lines.append(f"| {way} | {c['truth']} ({c['truth'] / n:.1%}) | {c['predicted']} "
                     f"({c['predicted'] / n:.1%}) | {c['within_75mm']} "
                     f"({c['within_75mm'] / n:.1%}) | {c['returned']} "
                     f"({c['returned'] / n:.1%}) |")
    return '\n'.join(lines)


def format_racket_tables(res: Dict[str, object]) -> str:
    """The benchmark's tables in Markdown."""
    lines = []
    if 'playable' in res:
        lines += [format_playable(res['playable']), '']
    for feed, rows in res['by_feed'].items():
        lines.append(f'{feed} incoming states, {res["layout"]} ({len(res["targets"])} targets '
                     f'x {res["balls_per_target"]} balls, seed {res["seed"]}'
                     + (f', predictor {res["predictor"]}, lead time {res["lead_time_s"]} s'
                        if feed in PREDICTED_FEEDS else '')
                     + (f', spin_source {PREDICTED_FEEDS[feed]}' if feed in PREDICTED_FEEDS
                        else '') + '):')
        lines.append('')
        lines.append('| planner | landed | returned | mean [mm] | SD [mm] | p95 [mm] | '
                     'in 40 cm | in 30 cm | in 20 cm | worst target 40 cm | p50 plan [ms] | '
                     'p99 plan [ms] | parameters | apex p50 / p95 [m] |')
        lines.append('|---|---|---|---|---|---|---|---|---|---|---|---|---|---|')
        for name, r in rows.items():
            lines.append(
                f'| {name} | {r["n_landed"]}/{r["n"]} | {r["returned_rate"] * 100:.1f}% | '
                f'{r["mean_error_mm"]:.1f} | {r["sd_error_mm"]:.1f} | {r["p95_error_mm"]:.1f} | '
                f'{r["success_40cm"] * 100:.1f}% | {r["success_30cm"] * 100:.1f}% | '
                f'{r["success_20cm"] * 100:.1f}% | '
                f'{r["worst_target_success_40cm"] * 100:.1f}% | {r["p50_plan_ms"]:.3f} | '
                f'{r["p99_plan_ms"]:.3f} | {r["parameters"]} | '
                f'{r["apex_height_m"]["p50"]:.2f} / {r["apex_height_m"]["p95"]:.2f} |')
        lines.append('')
        lines.append(f'{feed}: success inside 40 cm per spin class / mean error [mm]:')
        lines.append('')
        lines.append('| planner | ' + ' | '.join(SPIN_CLASSES) + ' |')
        lines.append('|---|' + '---|' * len(SPIN_CLASSES))
        for name, r in rows.items():
            cells = [f'{r["by_spin"][c]["success_40cm"] * 100:.0f}% / '
                     f'{r["by_spin"][c]["mean_error_mm"]:.0f}' for c in SPIN_CLASSES]
            lines.append(f'| {name} | ' + ' | '.join(cells) + ' |')
        lines.append('')
        lines.append(f'{feed}: success inside 40 cm per target (numbered row by row from '
                     'the net):')
        lines.append('')
        n_t = len(res['targets'])
        lines.append('| planner | ' + ' | '.join(str(i + 1) for i in range(n_t)) + ' |')
        lines.append('|---|' + '---|' * n_t)
        for name, r in rows.items():
            lines.append(f'| {name} | ' + ' | '.join(
                f'{t["success_40cm"] * 100:.0f}%' for t in r['by_target']) + ' |')
        lines.append('')
    if 'paper_protocol' in res:
        lines.append(format_paper_protocol(res['paper_protocol']))
        lines.append('')
    if 'ablation' in res:
        lines.append(format_ablation_table(res['ablation']))
        lines.append('')
    return '\n'.join(lines)
