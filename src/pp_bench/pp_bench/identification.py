"""`pp bench identification`: online identification of the racket contact, ball by ball.

A session of ``n_balls`` launcher balls in sequence (the four spin classes mixed, seeded;
targets cycling over paper 004's 3x3 grid) against one session racket of
pp_physics.params.RACKET_PRESETS (``worn``: k_e -10 %, k_v +30 %, a restitution that falls
with the impact speed; ``nominal``: the one the planners assume), each ball's racket drawn
around it with the simulated world's per-ball spread (pp_physics.randomize.sample_racket).
Each ball's request is the one the planner node makes from the `physics/ekf` prediction of
noisy observations of the incoming flight up to the lead time before the hit (the node's
default hit policy: pp_bringup.strike_balls.predicted_request); the free-speed physics
planner plans it and the referee (pp_sim.referee.judge_strike) executes the plan on the
ball's true flight (`planner` ``cascade``: the distilled cascade instead, which takes the
racket as inputs). Three rows, each its own session over the same balls and rackets:

* ``off``: the planner assumes the nominal racket throughout;
* ``on``: the planner plans with the estimate of a pp_racket.racket_model.RacketModelEstimator
  that a pp_racket.strike_observer.StrikeObserver feeds, as the planner node does: the
  return flight observed at the cameras' rate with the noise of triangulated real flights
  (pp_sim.dataset.ObservationConfig: 169 Hz, 2.2 mm along / 1.1 mm across) and
  ``drop_rate`` of its frames lost, its outgoing velocity fitted to the first states after
  the hit and paired with the goal (the predicted incoming velocity and spin, the racket
  normal and velocity);
* ``oracle``: the planner told the session racket's true coefficients (each ball's own
  per-ball draw stays unknown to it).

Figures per block of balls (1-20, 21-100, 101-200): landing error (mean, median) of the
balls that landed on the opponent's half, the share of all balls landing within 40 cm of
the target (a ball with no prediction, no plan, a miss, a net or an out counts as a
failure) and the returned rate; and the ``on`` row's coefficients after balls 1, 5, 10, 20,
50, 100 and 200 beside the truth, with the strikes used and refused.
"""

import math
import time
from dataclasses import asdict, dataclass, replace
from typing import Dict, List, Optional, Sequence

import numpy as np

from pp_bringup.strike_balls import incoming_balls, predicted_request
from pp_common import seeds
from pp_predict.hit import HitChooser
from pp_physics.contacts import racket_rebound
from pp_physics.params import RACKET_PRESETS, RacketParams
from pp_physics.randomize import sample_racket
from pp_racket.base import NoSolution, PlannerConfig, SPEED_FREE
from pp_racket.physics_planner import PhysicsPlanner
from pp_racket.racket_model import RacketModelEstimator
from pp_racket.registry import make_planner
from pp_racket.strike_observer import strike_of_plan, StrikeObserver
from pp_sim.dataset import ObservationConfig
from pp_sim.flight_samples import anisotropic_noise, sample_truth
from pp_sim.referee import judge_strike, OUTCOME_RETURNED, StrikeCommand

ROWS = ('off', 'on', 'oracle')
#: the planners that read the racket of their PlannerConfig (free speed): the physics
#: planner and the distilled cascade
PLANNERS = ('physics', 'cascade')
#: the out-of-model session racket (:class:`ShellRacket`)
OUT_OF_MODEL = 'out_of_model'
PRESETS = ('worn', 'nominal', OUT_OF_MODEL)
#: the blocks of balls the figures are given for: (first, last), 1-based
BLOCKS = ((1, 20), (21, 100), (101, 200))
#: after these balls the on row's coefficients are recorded
CHECKPOINTS = (1, 5, 10, 20, 50, 100, 200)
#: paper 004's 3x3 grid of the opponent's half (pp_bench.racket.GRID9)
TARGETS = tuple((x, y) for x in (1.5983, 2.0550, 2.5117) for y in (0.5083, 0.0, -0.5083))
#: the share of the return's frames lost
DROP_RATE = 0.05
#: [s] the return is observed this long after the hit (the fit takes the first 0.1 s)
OBSERVED = 0.25
LEAD_TIME = 0.1


@dataclass(frozen=True)
class ShellRacket:
    """An out-of-model racket, written apart from the planners' Eq. 2: a restitution that
    falls with the logarithm of the normal impact speed q [m/s], e(q) = e_max - e_drop
    ln(1 + q / q0); Coulomb friction ``mu`` on a thin-shell ball (the tangential impulse
    stops the slip, 2/5 of it, when friction allows, else slides: the table contact's
    law, pp_physics.contacts); and a face tilted ``tilt_deg`` from the commanded normal
    (about its horizontal in-face axis: the arm's calibration offset). Called like
    pp_physics.contacts.racket_rebound (its RacketParams are ignored: the per-ball spread
    scales e by k_e / 0.78 of the ball's draw, so that the hit-to-hit scatter stays)."""

    e_max: float = 0.86
    e_drop: float = 0.07
    q0: float = 2.0
    mu: float = 0.15
    tilt_deg: float = 1.0

    def restitution(self, q: float) -> float:
        """e(q) [-] at the normal impact speed q [m/s]."""
        return self.e_max - self.e_drop * math.log1p(q / self.q0)

    def __call__(self, v, w, orientation, racket_velocity, racket, ball):
        n = np.asarray(orientation, dtype=float)
        n = n / np.linalg.norm(n)
        axis = np.cross(n, [0.0, 0.0, 1.0])
        if np.linalg.norm(axis) > 1e-9:          # Rodrigues: n tilted about `axis`
            axis /= np.linalg.norm(axis)
            a = math.radians(self.tilt_deg)
            n = n * math.cos(a) + np.cross(axis, n) * math.sin(a)
        vr = np.asarray(racket_velocity, dtype=float)
        u0 = np.asarray(v, dtype=float) - vr
        un = float(u0 @ n)
        if un > 0.0:
            n, un = -n, -un
        if un == 0.0:
            raise ValueError('ball does not approach the racket face')
        q = -un
        e = self.restitution(q) * racket.k_e / 0.78
        r = ball.radius
        w = np.asarray(w, dtype=float)
        u_t = u0 - un * n
        slip = u_t - r * np.cross(w, n)
        size = float(np.linalg.norm(slip))
        friction = self.mu * (1.0 + e) * q
        dv = -0.4 * slip if friction >= 0.4 * size else -friction * slip / max(size, 1e-12)
        v1 = vr + u_t + dv + e * q * n
        w1 = w - (ball.mass * r / ball.inertia) * np.cross(n, dv)
        return v1, w1


@dataclass
class Ball:
    """One ball of the session: the incoming ball, its racket and the prediction's request
    (None: no prediction in time)."""

    incoming: object
    racket: RacketParams
    target: np.ndarray
    request: object
    spin: str


@dataclass
class Result:
    """One ball's outcome in one row."""

    landed: bool
    error: float = math.nan      #: [m] landing distance from the target
    planned: bool = False


def session_racket(preset: str) -> RacketParams:
    """The session racket's coefficients (the nominal ones for the out-of-model racket,
    whose law is :class:`ShellRacket`)."""
    return RacketParams() if preset == OUT_OF_MODEL else RACKET_PRESETS[preset]


def session_balls(preset: str, n_balls: int, seed: int, predictor) -> List[Ball]:
    """The session's balls (module doc): the same for every row."""
    session = session_racket(preset)
    per_class = -(-n_balls // 4)
    balls = incoming_balls(per_class, seed)
    order = np.random.default_rng([seed, 1]).permutation(len(balls))[:n_balls]
    rng_racket = np.random.default_rng([seed, 2])
    rng_obs = np.random.default_rng([seed, 3])
    out = []
    for k, i in enumerate(order):
        b = balls[int(i)]
        tx, ty = TARGETS[k % len(TARGETS)]
        target = np.array([tx, ty, 0.0])
        racket = sample_racket(rng_racket, session)
        req, spin = predicted_request(b, target, predictor, LEAD_TIME, rng_obs,
                                      chooser=HitChooser())
        out.append(Ball(b, racket, target, req, spin))
    return out


def observe_span(traj, t_from: float, t_to: float, rng: np.random.Generator,
                 obs: ObservationConfig = ObservationConfig(), drop_rate: float = DROP_RATE):
    """Frame times and noisy positions of the flight ``traj`` from t_from to t_to [s],
    ``drop_rate`` of the frames lost."""
    period = 1.0 / obs.fps
    times = t_from + rng.uniform(0.0, period) + np.arange(0.0, t_to - t_from, period)
    times = times[(times <= min(t_to, traj.t[-1])) & (times >= traj.t[0])]
    times = times[rng.random(len(times)) >= drop_rate]
    p, v, _ = sample_truth(traj, times)
    return times, p + anisotropic_noise(v, obs.noise_along, obs.noise_across, rng)


def best_fit(balls: Sequence[Ball], contact) -> RacketParams:
    """The planners' model fitted to the true strikes of a racket law: the estimator fed
    the truth (incoming state, the outgoing velocity) of the nominal planner's strikes on
    `balls`: the out-of-model session's oracle."""
    base = PlannerConfig(speed_mode=SPEED_FREE)
    planner = PhysicsPlanner(base)
    est = RacketModelEstimator(base, process_sd=(0.0, 0.0, 0.0))
    for ball in balls:
        inc = ball.incoming
        if ball.request is None:
            continue
        try:
            plan = planner.plan(replace(ball.request, hit_point=inc.p, ball_velocity=inc.v,
                                        ball_spin=inc.w, t_hit=inc.t_hit))
        except NoSolution:
            continue
        v1, _ = contact(inc.v, inc.w, plan.normal, plan.racket_velocity, ball.racket,
                        inc.serve.ball)
        est.observe(inc.v, inc.w, plan.normal, plan.racket_velocity, v1)
    return est.racket()


def run_row(row: str, balls: Sequence[Ball], session: RacketParams, seed: int,
            progress=None, contact=racket_rebound, planner_name: str = 'physics'):
    """(results per ball, the estimator or None) of one row (module doc), planned by the
    registry's `planner_name` at free speed."""
    base = PlannerConfig(speed_mode=SPEED_FREE)
    estimator = RacketModelEstimator(base) if row == 'on' else None
    observer = StrikeObserver(estimator) if estimator is not None else None
    calls: List = []         # observe's arguments, for the update's cost
    if estimator is not None:
        observe = estimator.observe

        def recorded(*args, **kwargs):
            calls.append((args, kwargs))
            return observe(*args, **kwargs)
        estimator.observe = recorded
    fixed = replace(base, racket=session) if row == 'oracle' else base
    planner = make_planner(planner_name, fixed)
    rng = np.random.default_rng([seed, 4])
    results, checkpoints, plan_ms = [], {}, []
    outcomes = {'used': 0, 'refused': 0, 'no_strike': 0}
    for k, ball in enumerate(balls, start=1):
        clock = 10.0 * k        # [s] ball k's own times on the session's clock
        if estimator is not None:
            planner = make_planner(planner_name, estimator.planner_config())
        req = ball.request
        res = Result(False)
        if req is not None:
            t0 = time.perf_counter()
            try:
                plan = planner.plan(req)
            except NoSolution:
                plan = None
            plan_ms.append((time.perf_counter() - t0) * 1e3)
            if plan is not None:
                res.planned = True
                inc = ball.incoming
                cmd = StrikeCommand(t=req.t_hit, hit_point=tuple(req.hit_point),
                                    orientation=tuple(plan.normal),
                                    racket_velocity=tuple(plan.racket_velocity),
                                    target=tuple(ball.target))
                verdict, ret = judge_strike(inc.trajectory, cmd, inc.serve.ball,
                                            inc.serve.table, ball.racket, contact=contact)
                if verdict.outcome == OUTCOME_RETURNED and verdict.landing_point is not None:
                    res.landed = True
                    res.error = float(np.hypot(*(verdict.landing_point[:2]
                                                 - ball.target[:2])))
                if observer is not None:
                    if ret is None:
                        outcomes['no_strike'] += 1
                    else:
                        strike = strike_of_plan(k, k, req, plan, planner.config.racket)
                        observer.on_goal(replace(strike, t_hit=clock + req.t_hit))
                        t_in = np.nextafter(req.t_hit, -math.inf)   # before the contact
                        for t, p in zip(*observe_span(inc.trajectory, req.t_hit - OBSERVED,
                                                      t_in, rng)):
                            observer.on_state(clock + t, p)
                        for t, p in zip(*observe_span(ret, req.t_hit, req.t_hit + OBSERVED,
                                                      rng)):
                            observer.on_state(clock + t, p)
                        for out in observer.poll(clock + req.t_hit + OBSERVED + 0.1):
                            outcomes['used' if out.used else 'refused'] += 1
        results.append(res)
        if estimator is not None and k in CHECKPOINTS:
            s = estimator.summary()
            checkpoints[str(k)] = {'coefficients': s['coefficients'], 'sd': s['sd'],
                                   'used': s['observations_used'],
                                   'refused': s['observations_refused']}
        if progress and k % 50 == 0:
            progress(f'{row}: {k} balls')
    extra = {'p50_plan_ms': float(np.median(plan_ms)) if plan_ms else math.nan}
    if estimator is not None:
        extra.update(checkpoints=checkpoints, strikes=outcomes,
                     final=estimator.summary(), update_cost=update_cost(calls))
    return results, extra


def block_figures(results: Sequence[Result], first: int, last: int) -> Dict[str, float]:
    """The figures of balls first..last (1-based, inclusive)."""
    part = results[first - 1:last]
    err = np.array([r.error for r in part if r.landed]) * 1e3
    n = max(1, len(part))
    return {'n': len(part), 'n_landed': int(len(err)),
            'mean_error_mm': float(err.mean()) if len(err) else math.nan,
            'median_error_mm': float(np.median(err)) if len(err) else math.nan,
            'success_40cm': sum(1 for r in part if r.landed and r.error < 0.4) / n,
            'returned_rate': sum(1 for r in part if r.landed) / n}


def bench_identification(n_balls: int = 200, presets: Sequence[str] = PRESETS,
                         seed: int = seeds.RACKET_IDENTIFICATION,
                         predictor_name: str = 'physics/ekf', progress=None,
                         fit: bool = True, planner: str = 'physics') -> Dict[str, object]:
    """The benchmark's figures (module doc) as a JSON-ready dict; `planner`: the
    registry's planner at free speed (PLANNERS)."""
    from pp_predict.registry import make_predictor

    unknown = [p for p in presets if p not in RACKET_PRESETS and p != OUT_OF_MODEL]
    if unknown:
        raise ValueError(f'unknown racket preset(s) {unknown}; known: '
                         f'{sorted(RACKET_PRESETS) + [OUT_OF_MODEL]}')
    if n_balls < 1:
        raise ValueError(f'balls must be >= 1, got {n_balls}')
    if planner not in PLANNERS:
        raise ValueError(f'planner {planner!r} is not one of {PLANNERS}')
    predictor = make_predictor(predictor_name)
    blocks = [(a, min(b, n_balls)) for a, b in BLOCKS if a <= n_balls]
    out: Dict[str, object] = {'balls': n_balls, 'seed': seed, 'predictor': predictor_name,
                              'planner': planner,
                              'lead_time_s': LEAD_TIME, 'drop_rate': DROP_RATE,
                              'racket': {}}
    for preset in presets:
        if progress:
            progress(f'{preset}: predicting {n_balls} balls')
        balls = session_balls(preset, n_balls, seed, predictor)
        contact = racket_rebound
        session = session_racket(preset)
        if preset == OUT_OF_MODEL:
            contact = ShellRacket()
            session = best_fit(balls, contact)
        entry: Dict[str, object] = {
            'truth': {k: float(getattr(session, k)) for k in ('k_e', 'k_e_slope', 'k_v',
                                                              'k_w')},
            'predicted_balls': sum(1 for b in balls if b.request is not None)}
        if preset == OUT_OF_MODEL:
            entry['law'] = asdict(contact)
            entry['truth_is'] = "the best fit of the planners' model to the true strikes"
        for row in ROWS:
            results, extra = run_row(row, balls, session, seed, progress, contact, planner)
            entry[row] = {f'balls_{a}_{b}': block_figures(results, a, b) for a, b in blocks}
            entry[row]['p50_plan_ms'] = extra.pop('p50_plan_ms')
            if row == 'on':
                entry['coefficients'] = dict(extra, truth=entry['truth'])
        entry['targets'] = targets_met(entry, blocks[-1])
        out['racket'][preset] = entry
    if fit:
        out['fit_check'] = fit_checks(progress)
    return out


def targets_met(entry: Dict[str, object], block) -> Dict[str, object]:
    """The issue's targets on the last block: worn on <= 1.15 x oracle and <= 0.6 x off;
    nominal on <= 1.05 x off (mean landing error)."""
    key = f'balls_{block[0]}_{block[1]}'
    on, off, oracle = (entry[r][key]['mean_error_mm'] for r in ('on', 'off', 'oracle'))
    return {'on_over_oracle': on / oracle if oracle else math.nan,
            'on_over_off': on / off if off else math.nan}


def format_identification(res: Dict[str, object]) -> str:
    """The tables of the benchmark."""
    lines = [f'pp bench identification: {res["balls"]} balls per session, planner '
             f'{res["planner"]} (free speed), predictor {res["predictor"]}, seed {res["seed"]}']
    for preset, e in res['racket'].items():
        t = e['truth']
        lines.append('')
        lines.append(f'racket {preset}: k_e {t["k_e"]:.3f}, k_e_slope {t["k_e_slope"]:+.4f} '
                     f's/m, k_v {t["k_v"]:.3f} ({e["predicted_balls"]} balls predicted in time)')
        keys = [k for k in e['off'] if k.startswith('balls_')]
        heads = [k.replace('balls_', 'balls ') for k in keys]
        lines.append(f'{"row":8s}' + ''.join(f'{h:>30s}' for h in heads))
        lines.append(f'{"":8s}' + ''.join(f'{"mean / median mm, 40cm, ret":>30s}'
                                          for _ in keys))
        for row in ROWS:
            cells = []
            for k in keys:
                f = e[row][k]
                cells.append(f'{f["mean_error_mm"]:7.1f} / {f["median_error_mm"]:6.1f}, '
                             f'{100 * f["success_40cm"]:4.0f}%, {100 * f["returned_rate"]:4.0f}%')
            lines.append(f'{row:8s}' + ''.join(f'{c:>30s}' for c in cells))
        tm = e['targets']
        lines.append(f'last block: on / oracle {tm["on_over_oracle"]:.3f}, on / off '
                     f'{tm["on_over_off"]:.3f}')
        c = e['coefficients']
        lines.append(f'{"after ball":>10s} {"k_e":>14s} {"k_e_slope":>16s} {"k_v":>14s} '
                     f'{"used":>5s} {"refused":>7s}')
        for k, cp in c['checkpoints'].items():
            co, sd = cp['coefficients'], cp['sd']
            lines.append(f'{k:>10s} {co["k_e"]:7.3f}+-{sd["k_e"]:.3f} '
                         f'{co["k_e_slope"]:+8.4f}+-{sd["k_e_slope"]:.4f} '
                         f'{co["k_v"]:7.3f}+-{sd["k_v"]:.3f} {cp["used"]:5d} '
                         f'{cp["refused"]:7d}')
        lines.append(f'{"truth":>10s} {t["k_e"]:7.3f}{"":7s} {t["k_e_slope"]:+8.4f}{"":8s} '
                     f'{t["k_v"]:7.3f}')
        refused = c['final']['refused_by_reason']
        lines.append('strikes refused by reason: ' + ', '.join(
            f'{k} {v}' for k, v in refused.items()) + f'; no strike {c["strikes"]["no_strike"]}')
        cost = c['update_cost']
        lines.append(f'estimator update: p50 {cost["p50_us"]:.1f} us, p99 {cost["p99_us"]:.1f} us '
                     f'({cost["updates"]} updates)')
    if 'fit_check' in res:
        lines += ['', 'return-flight fit, 8-100 ms after a contact (a bounce) taken back to it, '
                  'against a fit centred on it [m/s]:',
                  f'{"flights":>14s} {"n":>5s} {"bias x / y / z":>24s} {"sd x / y / z":>24s}']
        for name, f in res['fit_check'].items():
            if not f.get('flights'):
                lines.append(f'{name:>14s} {0:5d} (none: {f.get("missing", "no flight")})')
                continue
            b, sd = f['mean_error_m_s'], f['sd_error_m_s']
            lines.append(f'{name:>14s} {f["flights"]:5d} '
                         f'{" / ".join(f"{x:+.3f}" for x in b):>24s} '
                         f'{" / ".join(f"{x:.3f}" for x in sd):>24s}')
    return '\n'.join(lines)


#: [s] the virtual contact of the fit check is this long after a flight's bounce (the
#: reference fit, centred on it, then sees only the flight after the bounce)
CHECK_AFTER_BOUNCE = 0.045
#: [s] half the span of the reference fit centred on the virtual contact
REFERENCE_HALF_SPAN = 0.04


def fit_check(trajectories) -> Dict[str, object]:
    """The return-flight fit (pp_racket.strike_observer.fit_outgoing) on flights leaving a
    contact: each flight's table bounce stands for the racket, and a virtual hit
    CHECK_AFTER_BOUNCE after it; the fit of the states 8-100 ms after that hit, taken back
    to it, against the reference: the same model fitted to the states within
    REFERENCE_HALF_SPAN on both sides of it (no extrapolation). Errors per axis [m/s]: the
    mean (bias) and the standard deviation."""
    from pp_racket.strike_observer import fit_outgoing, WINDOW
    errors = []
    for tr in trajectories:
        t, p = np.asarray(tr.t, dtype=float), np.asarray(tr.p, dtype=float)
        if len(t) < 20:
            continue
        k = int(np.argmin(p[:, 2]))
        if not 0 < k < len(t) - 1 or p[k, 2] > 0.06:
            continue
        t_hit = t[k] + CHECK_AFTER_BOUNCE
        win = (t >= t_hit + WINDOW[0]) & (t <= t_hit + WINDOW[1])
        ref = np.abs(t - t_hit) <= REFERENCE_HALF_SPAN
        if win.sum() < 8 or ref.sum() < 8 or t[ref].min() <= t[k] or \
                t[win].max() < t_hit + 0.8 * WINDOW[1]:
            continue
        try:
            v = fit_outgoing(t[win], p[win], t_hit).velocity
            v_ref = fit_outgoing(t[ref], p[ref], t_hit).velocity
        except ValueError:
            continue
        errors.append(v - v_ref)
    e = np.array(errors).reshape(-1, 3)
    return {'flights': int(len(e)),
            'mean_error_m_s': e.mean(axis=0).tolist() if len(e) else [math.nan] * 3,
            'sd_error_m_s': e.std(axis=0).tolist() if len(e) else [math.nan] * 3}


def fit_checks(progress=None) -> Dict[str, Dict[str, object]]:
    """:func:`fit_check` on the simulated test flights (in model and out of model, seeds
    of the predictors' tests) and on the real set (whole), as there are."""
    from pp_bringup import data_sets
    from pp_common.trajectory_io import read_trajectories
    out = {}
    for name, truth, seed in (('simulated', 'in-model', seeds.PREDICT_TEST),
                              ('out_of_model', 'out-of-model', seeds.PREDICT_TEST_OUT_OF_MODEL)):
        if progress:
            progress(f'fit check: {name} flights')
        out[name] = fit_check(read_trajectories(data_sets.dataset(300, seed, truth=truth)))
    real = data_sets.real_set_path()
    if real.exists():
        out['real'] = fit_check(read_trajectories(real))
    else:
        out['real'] = {'flights': 0, 'missing': str(real)}
    return out


def update_cost(strikes: Sequence, repeats: int = 5) -> Dict[str, float]:
    """The estimator's update time [us] over the strikes (observe's arguments) of a
    session, each taken by a fresh estimator ``repeats`` times: median and p99."""
    times = []
    for _ in range(repeats):
        est = RacketModelEstimator(PlannerConfig(speed_mode=SPEED_FREE))
        for args, kwargs in strikes:
            t0 = time.perf_counter()
            est.observe(*args, **kwargs)
            times.append(time.perf_counter() - t0)
    us = np.array(times) * 1e6
    return {'updates': int(len(us)), 'p50_us': float(np.median(us)) if len(us) else math.nan,
            'p99_us': float(np.percentile(us, 99)) if len(us) else math.nan}


def main_figures(res: Dict[str, object]) -> Optional[Dict[str, float]]:
    """The headline ratios, per preset."""
    return {p: e['targets'] for p, e in res['racket'].items()}
