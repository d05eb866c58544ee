"""The distilled cascade's teacher data: launcher balls, random targets over the opponent's
half, and the free-speed physics planner's exact plans for them (no rclpy).

One set (:func:`generate`) is drawn like this, on the simulator calibrated to real flights
(the launcher's default C_D, e and mu spreads, `pp sim calibrate-real`):

1. ``n_per_class`` launcher serves of each spin class (topspin, backspin, nospin,
   sidespin), each taken where its true flight crosses a hit plane x ~ U(HIT_X) after its
   bounce (pp_bringup.strike_balls);
2. ``targets_per_ball`` targets per ball, uniform over the opponent's half less a 5 cm
   margin (TARGET_MARGIN), and for each (ball, target) a racket drawn uniformly over
   pp_racket.distilled.RACKET_RANGE (k_e 0.62-0.90, k_v 0.28-0.62 with k_w tied to it,
   k_e_slope -0.025-0.010 s/m): around the nominal (0.78, 0.40, 0), wide enough for a worn
   rubber (RACKET_PRESETS['worn']: 0.702, 0.52, -0.015) and more, so that a racket
   identified on the robot is inside it. The range of the slope leans negative, as a
   rubber's restitution falls with the impact speed; past -0.025 s/m the restitution at
   the hardest impacts (about 8 m/s) falls under 0.55 at the low k_e;
3. the teacher, the physics planner in free speed told that racket (PlannerConfig's
   other defaults, the return limits included), plans each (ball, target) from the true
   state at the hit; a pair it finds no solution for is left out (counted);
4. with ``predicted_share`` > 0, that share of the balls also goes in as the predicted feed
   gives it: the `physics/ekf` predictor on noisy observations (169 Hz, 3 mm / 1 mm) up to
   a lead time ~ U(LEAD_TIME) before the hit, its request made as the planner node makes it
   (spin_source auto: the prediction's spin at the strike). Those rows carry the
   predicted hit point, velocity and spin as inputs and the truth's teacher plan as labels,
   so the student learns what a noisy input asks for.

Arrays, one row per (ball, target, feed): ``x`` (N, 11), the inputs of
pp_racket.distilled.INPUTS; ``racket`` (N, 3), the row's racket
(pp_racket.distilled.RACKET_INPUTS); ``y`` (N, 5), the OUTPUTS; ``ball`` (the ball's
index), ``predicted`` (bool), ``spin_class``. The rackets come from their own random
stream, so a set's balls and targets are those of the same seed without them.
:func:`executed_errors` flies a planner's plans for rows of a set against the rows' true
balls and rackets (the referee) for the hard examples and the validation figures.
"""

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pp_bringup.strike_balls import (execute, IncomingBall, incoming_balls,
                                     predicted_request, SPIN_CLASSES, true_request)
from pp_common.model_files import save_npz
from pp_physics.params import RacketParams, TableParams
from pp_racket.base import NoSolution, Planner, PlannerConfig, SPEED_FREE, StrikeRequest
from pp_racket.distilled import features, RACKET_INPUTS, RACKET_RANGE, racket_of
from pp_racket.physics_planner import PhysicsPlanner
from pp_sim.referee import OUTCOME_RETURNED

#: [m] range of the hit planes the balls are taken at (the benchmark's is 0.40 m)
HIT_X = (0.25, 0.55)
#: [m] targets keep this far from the opponent half's edges and the net
TARGET_MARGIN = 0.05
#: [s] range of the lead times of the predicted rows (the benchmark's is 0.10 s)
LEAD_TIME = (0.06, 0.16)

ProgressFn = Callable[[str], None]
#: a planner told a racket (the teacher, a student): PlannerConfig.racket
PlannerFn = Callable[[RacketParams], Planner]


@dataclass
class TeacherSet:
    """A teacher data set: the arrays of the module docstring, per row also the hit time
    ``t_hit`` and the incoming vertical acceleration ``a_z`` of its request, and the balls
    (None until :func:`with_balls` draws them again)."""

    x: np.ndarray
    racket: np.ndarray
    y: np.ndarray
    ball: np.ndarray
    predicted: np.ndarray
    spin_class: np.ndarray
    targets: np.ndarray            #: (N, 3) the rows' targets (z = 0)
    t_hit: np.ndarray
    a_z: np.ndarray
    info: Dict[str, object]
    balls: Optional[List[IncomingBall]] = None

    ARRAYS = ('x', 'racket', 'y', 'ball', 'predicted', 'spin_class', 'targets', 't_hit',
              'a_z')

    def request(self, i: int) -> StrikeRequest:
        """The planner's request of row i (its inputs; the spin zero where none was given)."""
        x = self.x[i]
        return StrikeRequest(hit_point=x[0:3], ball_velocity=x[5:8], target=self.targets[i],
                             ball_acceleration_z=float(self.a_z[i]), ball_spin=x[8:11],
                             t_hit=float(self.t_hit[i]))

    def racket_params(self, i: int) -> RacketParams:
        """The racket of row i (k_w tied to k_v)."""
        return racket_of(self.racket[i])

    def plan_inputs(self) -> np.ndarray:
        """(N, 14) the rows' PLAN_INPUTS (the request's numbers, then the racket's): what
        the trainer takes."""
        return np.concatenate([self.x, self.racket], axis=1)

    def subset(self, rows) -> 'TeacherSet':
        rows = np.asarray(rows)
        return TeacherSet(*(getattr(self, k)[rows] for k in self.ARRAYS), dict(self.info),
                          self.balls)

    def __len__(self) -> int:
        return len(self.x)


def save(data: TeacherSet, path) -> Path:
    """The set's arrays and info (JSON) as one .npz (the balls are drawn again on load)."""
    return save_npz(path, {k: getattr(data, k) for k in TeacherSet.ARRAYS},
                    metadata=data.info)


def load(path) -> TeacherSet:
    """A set written by :func:`save`, without its balls."""
    with np.load(path, allow_pickle=False) as z:
        arrays = [z[k] for k in TeacherSet.ARRAYS]
        info = json.loads(str(z['metadata']))
    return TeacherSet(*arrays, info)


def with_balls(data: TeacherSet) -> TeacherSet:
    """The set with its balls drawn again (the launcher is seeded: the same balls)."""
    if data.balls is None:
        data.balls = incoming_balls(int(data.info['n_per_class']), int(data.info['seed']),
                                    strike_x=_hit_plane)
    return data


def cached(path: Path, n_per_class: int, seed: int, predicted_share: float,
           progress: Optional[ProgressFn] = None) -> TeacherSet:
    """The set of :func:`generate`, read from `path` or generated into it."""
    if path.is_file():
        data = load(path)
        if (data.info.get('seed'), data.info.get('n_per_class'),
                data.info.get('predicted_share'), data.info.get('racket_range')) == (
                    seed, n_per_class, predicted_share, _racket_range_info()):
            return data
    if progress:
        progress(f'generating {path.name} (seed {seed}, {n_per_class} balls per spin class)')
    data = generate(n_per_class, seed, predicted_share=predicted_share, progress=progress)
    save(data, path)
    return data


def _hit_plane(rng: np.random.Generator) -> float:
    return float(rng.uniform(*HIT_X))


def random_targets(rng: np.random.Generator, n: int,
                   table: TableParams = TableParams()) -> np.ndarray:
    """`n` targets (z = 0) uniform over the opponent's half less TARGET_MARGIN."""
    x = rng.uniform(table.net_x + TARGET_MARGIN, table.length - TARGET_MARGIN, n)
    y = rng.uniform(-(table.half_width - TARGET_MARGIN), table.half_width - TARGET_MARGIN, n)
    return np.stack([x, y, np.zeros(n)], axis=1)


def _racket_range_info() -> Dict[str, List[float]]:
    return {k: [float(v) for v in RACKET_RANGE[k]] for k in ('k_e', 'k_v', 'k_e_slope')}


def random_rackets(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) rackets (RACKET_INPUTS: k_e, k_v, k_e_slope) uniform over RACKET_RANGE."""
    keys = [name[len('racket_'):] for name in RACKET_INPUTS]
    return np.stack([rng.uniform(*RACKET_RANGE[k], n) for k in keys], axis=1)


def teacher(racket: Optional[RacketParams] = None) -> PhysicsPlanner:
    """The teacher: the physics planner, free racket speed, told `racket` (PlannerConfig's
    nominal one by default; its other defaults)."""
    config = PlannerConfig(speed_mode=SPEED_FREE)
    if racket is not None:
        config = PlannerConfig(speed_mode=SPEED_FREE, racket=racket)
    return PhysicsPlanner(config)


def _row(req: StrikeRequest, plan) -> Tuple[np.ndarray, np.ndarray]:
    w = req.ball_spin if req.ball_spin is not None else np.zeros(3)
    x = features(req.hit_point, req.target, req.ball_velocity, w)[0]
    y = np.array([*plan.outgoing_velocity, plan.flight_time, plan.apex_height])
    return x, y


def generate(n_per_class: int, seed: int, targets_per_ball: int = 8,
             predicted_share: float = 0.0, progress: Optional[ProgressFn] = None
             ) -> TeacherSet:
    """A teacher set (see the module docstring) drawn with `seed`."""
    from pp_predict.registry import make_predictor

    t_start = time.perf_counter()
    balls = incoming_balls(n_per_class, seed, strike_x=_hit_plane)
    rng = np.random.default_rng([seed, 11])
    racket_rng = np.random.default_rng([seed, 12])
    predictor = make_predictor('physics/ekf') if predicted_share > 0 else None
    rows: List[tuple] = []
    no_solution = no_prediction = 0

    def add(i: int, req: StrikeRequest, racket, plan, target, predicted: bool) -> None:
        """A row: the request's inputs and racket, the plan's numbers (for a predicted
        request, the truth's plan)."""
        x, y = _row(req, plan)
        rows.append((x, racket, y, i, predicted, SPIN_CLASSES.index(balls[i].spin_class),
                     target, req.t_hit, req.ball_acceleration_z))

    for i, ball in enumerate(balls):
        targets = random_targets(rng, targets_per_ball)
        rackets = random_rackets(racket_rng, targets_per_ball)
        plans = []
        for target, racket in zip(targets, rackets):
            req = true_request(ball, target)
            try:
                plans.append((target, racket, teacher(racket_of(racket)).plan(req)))
            except NoSolution:
                no_solution += 1
                continue
            add(i, req, racket, plans[-1][2], target, False)
        if predictor is not None and plans and rng.random() < predicted_share:
            lead = float(rng.uniform(*LEAD_TIME))
            for target, racket, plan in plans:
                req, _ = predicted_request(ball, target, predictor, lead, rng)
                if req is None:
                    no_prediction += 1
                    break
                add(i, req, racket, plan, target, True)
        if progress and (i + 1) % 500 == 0:
            progress(f'teacher data seed {seed}: {i + 1}/{len(balls)} balls, {len(rows)} rows')
    info = {'seed': seed, 'n_per_class': n_per_class, 'balls': len(balls),
            'targets_per_ball': targets_per_ball, 'predicted_share': predicted_share,
            'hit_x': list(HIT_X), 'target_margin_m': TARGET_MARGIN,
            'lead_time_s': list(LEAD_TIME), 'rows': len(rows),
            'predicted_rows': sum(1 for r in rows if r[4]), 'teacher_no_solution': no_solution,
            'no_prediction': no_prediction, 'racket_range': _racket_range_info(),
            'teacher': "physics (free speed, told each row's racket, defaults otherwise)",
            'generation_s': round(time.perf_counter() - t_start, 1)}
    columns = list(zip(*rows)) or [()] * 9
    x, racket, y, ball, predicted, spin_class, targets, t_hit, a_z = (np.array(c)
                                                                      for c in columns)
    if not rows:
        x, racket, y = np.zeros((0, 11)), np.zeros((0, 3)), np.zeros((0, 5))
    return TeacherSet(x, racket, y, ball, predicted.astype(bool), spin_class, targets, t_hit,
                      a_z, info, balls)


def executed_errors(planner_for: PlannerFn, data: TeacherSet,
                    rows: Optional[Sequence[int]] = None, in_model: bool = False,
                    racket: Optional[RacketParams] = None,
                    told: Optional[RacketParams] = None) -> np.ndarray:
    """[m] the landing error of the plan of `planner_for(racket)` for each row (all rows by
    default), flown against the row's true ball and the row's racket (pp_sim.referee); inf
    where it finds no plan or the return does not land on the opponent's half.

    `racket`: every row flown against this racket instead of its own, and the planner told
    it; `told`: the planner told this racket instead (a planner that does not know the
    racket it strikes with). `in_model`: the return flies with the planners' nominal ball
    coefficients (the teacher's model, where the teacher's own plans land on their
    targets), not the ball's own."""
    rows = range(len(data)) if rows is None else rows
    balls = with_balls(data).balls
    return_ball = PlannerConfig().ball if in_model else None
    fixed = {}
    if racket is not None or told is not None:
        fixed['planner'] = planner_for(told or racket)
    out = []
    for i in rows:
        req, target = data.request(i), data.targets[i]
        hit_with = racket or data.racket_params(i)
        planner = fixed.get('planner') or planner_for(hit_with)
        try:
            plan = planner.plan(req)
        except NoSolution:
            out.append(np.inf)
            continue
        v = execute(balls[data.ball[i]], req, plan, target, hit_with, return_ball)
        if v.outcome == OUTCOME_RETURNED and v.landing_point is not None:
            out.append(float(np.hypot(v.landing_point[0] - target[0],
                                      v.landing_point[1] - target[1])))
        else:
            out.append(np.inf)
    return np.array(out)
