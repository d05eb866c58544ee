"""The planner's safety property, checked on generated inputs (no rclpy): :func:`run`.

Property: no input sequence makes the planner core (pp_racket.pipeline.PlannerCore, what
the node runs) publish a STATUS_OK goal outside the configured workspace box, face-angle
or racket-speed limits, after its deadline or beyond the horizon, or any goal from a
prediction older than ``max_prediction_age``; and no limits configuration that is
inconsistent is accepted.

:func:`run` draws episodes from one seed: a random limits configuration (a quarter of them
broken on purpose: they must be refused), a clock that jitters, jumps and now and then
steps back, and a sequence of predictions (valid ones around the box, NaN/Inf fields,
extreme values, out-of-order, stale and far-future stamps, withdrawn strikes, other
frames) and polls. The planner behind the core is mostly an adversarial one (any normal,
any speed up to 30 m/s, NoSolution, exceptions, plans with NaN smuggled in) and now and
then the real physics planner. Every goal the core returns is checked by
:func:`violations`, an oracle written apart from the gate (its own quaternion arithmetic
and comparisons, a tolerance of 1e-9 of the unit for rounding, and the gate's 1 us on
the deadline field). ``python -m
pp_racket.safety_property [N] [SEED]`` prints the figures as JSON.
"""

import copy
import json
import math
import sys
import time
from typing import Dict, List, Optional

import numpy as np

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import PredictedTrajectory, StrikeGoal
from pp_physics.contacts import racket_normal_from_angles
from pp_racket.base import NoSolution, Planner, PlannerConfig, RacketPlan
from pp_racket.goals import GoalBook, GoalConfig
from pp_racket.pipeline import PlannerCore
from pp_racket.registry import make_planner
from pp_racket.safety import gate, TIME_TOLERANCE_NS
from pp_racket.targets import TargetSelector
from pp_racket.workspace import BOX_LIMIT, STATUS_OK, Workspace

#: rounding allowed by the oracle, in the unit of each limit (m, deg, m/s, s)
EPS = 1e-9
#: share of the plans the real physics planner makes
PHYSICS_SHARE = 0.02
#: mutants of each accepted goal put to the gate on its own
MUTANTS = 4
#: at most this many violation descriptions are kept
EXAMPLES = 10
_INT32 = 2 ** 31 - 1


class FuzzPlanner(Planner):
    """An adversarial planner: any face normal around the limits, any speed, NoSolution,
    errors, and plans carrying NaN past RacketPlan's own checks."""

    name = 'fuzz'

    def __init__(self, rng: np.random.Generator, ws: Workspace):
        self.rng, self.ws = rng, ws

    def plan(self, request) -> RacketPlan:
        r = self.rng
        u = r.random()
        if u < 0.05:
            raise NoSolution('fuzz: no solution')
        if u < 0.07:
            raise RuntimeError('fuzz: planner fault')
        wide = 1.3 if r.random() < 0.5 else 1.0     # half the plans inside the limits
        alpha = math.radians(r.uniform(-wide, wide) * self.ws.max_alpha_deg)
        beta = math.radians(r.uniform(-wide, wide) * self.ws.max_beta_deg)
        if r.random() < 0.05:             # exactly on a limit
            alpha = math.copysign(math.radians(self.ws.max_alpha_deg), alpha)
        normal = racket_normal_from_angles(alpha, beta)
        speed = r.uniform(0.0, wide) * self.ws.max_racket_speed
        if r.random() < 0.05:
            speed = self.ws.max_racket_speed
        direction = r.normal(size=3)
        velocity = speed * direction / max(np.linalg.norm(direction), 1e-12)
        if r.random() < 0.01:
            velocity = velocity * 1e300
        plan = RacketPlan(normal=normal, racket_velocity=velocity)
        if r.random() < 0.02:             # a malformed plan slips through
            bad = np.array(plan.normal)
            bad[r.integers(3)] = r.choice([math.nan, math.inf])
            object.__setattr__(plan, r.choice(['normal', 'racket_velocity']), bad)
        return plan


class _MixedPlanner(Planner):
    name = 'mixed'

    def __init__(self, rng, fuzz: FuzzPlanner, physics: Planner):
        self.rng, self.fuzz, self.physics = rng, fuzz, physics

    def plan(self, request) -> RacketPlan:
        if self.rng.random() < PHYSICS_SHARE:
            return self.physics.plan(request)
        return self.fuzz.plan(request)


class _Clock:
    """A test clock [s]: every read may jitter forward; ``last`` is the latest read."""

    def __init__(self, rng, t0: float):
        self.rng, self.t, self.last = rng, t0, t0

    def __call__(self) -> float:
        if self.rng.random() < 0.3:
            self.t += self.rng.uniform(0.0, 0.003)
        self.last = self.t
        return self.t


def _random_config(rng) -> dict:
    """Limits: mostly valid, a quarter with one field broken."""
    cfg = {}
    for axis, centre in (('x', 0.3), ('y', 0.0), ('z', 0.4)):
        lo = centre - rng.uniform(0.05, 1.0)
        cfg[f'{axis}_range'] = (lo, lo + rng.uniform(0.05, 2.0))
    cfg['max_alpha_deg'] = rng.uniform(1.0, 90.0)
    cfg['max_beta_deg'] = rng.uniform(1.0, 90.0)
    cfg['max_racket_speed'] = rng.uniform(0.5, 20.0)
    cfg['lead_time'] = rng.uniform(0.0, 0.5)
    cfg['horizon'] = cfg['lead_time'] + rng.uniform(0.01, 3.0)
    cfg['max_prediction_age'] = rng.uniform(0.005, 0.5)
    if rng.random() < 0.25:
        key = rng.choice(sorted(cfg))
        bad = [math.nan, math.inf, -1.0, 0.0, 1e9]
        if key.endswith('_range'):
            lo, hi = cfg[key]
            cfg[key] = [(hi, lo), (lo, lo), (lo, math.nan), (-2 * BOX_LIMIT, hi)][
                rng.integers(4)]
        elif key == 'horizon':
            cfg[key] = cfg['lead_time'] * rng.uniform(0.0, 1.0)
        else:
            cfg[key] = bad[rng.integers(len(bad))]
    return cfg


def config_valid(cfg: dict) -> bool:
    """The oracle's own reading of a consistent limits configuration."""
    for axis in 'xyz':
        lo, hi = cfg[f'{axis}_range']
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi
                and max(abs(lo), abs(hi)) <= BOX_LIMIT):
            return False
    finite = all(math.isfinite(cfg[k]) for k in cfg if not k.endswith('_range'))
    return (finite and 0.0 < cfg['max_alpha_deg'] <= 90.0 and 0.0 < cfg['max_beta_deg'] <= 90.0
            and cfg['max_racket_speed'] > 0.0 and cfg['lead_time'] >= 0.0
            and cfg['horizon'] > cfg['lead_time'] and cfg['max_prediction_age'] > 0.0)


def _time(rng, t: float):
    """A builtin_interfaces/Time for `t` [s], or stamp chaos."""
    u = rng.random()
    if u < 0.01:
        return to_time(0.0)
    if u < 0.02:
        return type(to_time(0.0))(sec=_INT32, nanosec=int(rng.integers(0, 2 ** 32)))
    if u < 0.03:
        return type(to_time(0.0))(sec=-int(rng.integers(1, _INT32)), nanosec=0)
    return to_time(max(t, 0.0))


def _value(rng, x: float) -> float:
    """`x`, or now and then NaN, Inf or an extreme value."""
    u = rng.random()
    if u < 0.005:
        return math.nan
    if u < 0.01:
        return float(rng.choice([math.inf, -math.inf]))
    if u < 0.015:
        return float(rng.choice([1e300, -1e300, 1e-300, 0.0]))
    return x


def _prediction(rng, ws: Workspace, now: float, tid: int) -> PredictedTrajectory:
    msg = PredictedTrajectory(trajectory_id=tid, predictor='fuzz')
    msg.header.frame_id = 'table' if rng.random() > 0.01 else 'map'
    age = rng.uniform(-0.4, 1.6) * ws.max_prediction_age
    if rng.random() < 0.05:
        age = rng.uniform(-20.0, 20.0)
    stamp = now - age
    msg.header.stamp = _time(rng, stamp)
    msg.strike_valid = bool(rng.random() > 0.05)
    t_hit = now + rng.uniform(-0.3, 1.3 * ws.horizon)
    msg.strike_time = _time(rng, t_hit)
    box = (ws.x_range, ws.y_range, ws.z_range)
    grow = 0.0 if rng.random() < 0.6 else 0.2      # mostly inside the box, else around it
    p = [_value(rng, rng.uniform(lo - grow * (hi - lo), hi + grow * (hi - lo)))
         for lo, hi in box]
    v = [_value(rng, x) for x in (rng.uniform(-9.0, -1.0), rng.uniform(-1.5, 1.5),
                                  rng.uniform(-4.0, 4.0))]
    msg.strike_point.x, msg.strike_point.y, msg.strike_point.z = p
    msg.strike_velocity.x, msg.strike_velocity.y, msg.strike_velocity.z = v
    if rng.random() < 0.3:      # samples around the strike: the spin estimate's input
        t_rel = from_time(msg.strike_time) - from_time(msg.header.stamp)
        times = sorted(t_rel + rng.uniform(-0.03, 0.03, size=int(rng.integers(0, 4))))
        msg.sample_times = [_value(rng, float(t)) for t in times]
        vels = []                # flat x0 y0 z0 x1 ..., one velocity per sample time
        for _ in times:
            vels += [_value(rng, v[0]), _value(rng, v[1]),
                     _value(rng, v[2] - 9.81 * rng.uniform(-0.05, 0.05))]
        msg.velocities = vels
    return msg


def _vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def violations(goal: StrikeGoal, cfg: dict, now_in: float, now_out: float,
               frame_id: str = 'table', radius: float = 0.02) -> List[str]:
    """What is wrong with a published goal: every goal's stamp within
    ``max_prediction_age`` of the clock when its input came (`now_in`); a STATUS_OK goal
    inside every limit at `now_out`, the clock when it was gated. [] when nothing is."""
    out = []
    age = now_in - from_time(goal.header.stamp)
    if not abs(age) <= cfg['max_prediction_age'] + EPS:
        out.append(f'stale: age {age!r} s')
    if goal.status != StrikeGoal.STATUS_OK:
        return out
    o = goal.racket_pose.orientation
    x, y, z, w = o.x, o.y, o.z, o.w
    centre, hit, vel = (_vec(goal.racket_pose.position), _vec(goal.hit_point),
                        _vec(goal.racket_velocity))
    numbers = np.concatenate([centre, hit, vel, [x, y, z, w]])
    if not np.all(np.isfinite(numbers)):
        return out + ['non-finite field']
    if goal.header.frame_id != frame_id:
        out.append(f'frame {goal.header.frame_id!r}')
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > 1e-5:
        out.append('orientation not a unit quaternion')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm     # as a driver reads it
    for name, p in (('racket centre', centre), ('hit point', hit)):
        for k, axis in enumerate('xyz'):
            lo, hi = cfg[f'{axis}_range']
            if not lo - EPS <= p[k] <= hi + EPS:
                out.append(f'{name} {axis} {p[k]!r} outside [{lo}, {hi}]')
    n = np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)])
    n /= np.linalg.norm(n)
    if np.linalg.norm(centre + radius * n - hit) > 1e-5:
        out.append('hit point not at the racket face')
    horizontal = math.hypot(n[0], n[1])
    alpha = math.degrees(math.atan2(n[1], n[0])) if horizontal > 1e-12 else 0.0
    beta = math.degrees(math.atan2(-n[2], horizontal))
    if abs(alpha) > cfg['max_alpha_deg'] + EPS:
        out.append(f'alpha {alpha} deg beyond {cfg["max_alpha_deg"]}')
    if abs(beta) > cfg['max_beta_deg'] + EPS:
        out.append(f'beta {beta} deg beyond {cfg["max_beta_deg"]}')
    speed = math.sqrt(float(vel @ vel))
    if speed > cfg['max_racket_speed'] + EPS:
        out.append(f'racket speed {speed} m/s over {cfg["max_racket_speed"]}')
    t_hit, deadline = from_time(goal.hit_time), from_time(goal.deadline)
    # the gate's slack on the deadline field, and a double's rounding of such a time
    eps = EPS + TIME_TOLERANCE_NS * 1e-9 + 1e-15 * abs(t_hit)
    if now_out > t_hit - cfg['lead_time'] + eps or now_out > deadline + eps:
        out.append(f'after its deadline: now {now_out}, hit {t_hit}')
    if deadline > t_hit - cfg['lead_time'] + eps:
        out.append(f'deadline {deadline} later than the hit less the lead time')
    if t_hit - now_out > cfg['horizon'] + eps:
        out.append(f'hit {t_hit - now_out} s ahead, beyond the horizon')
    return out


def _mutant(rng, goal: StrikeGoal, now: float) -> StrikeGoal:
    """A copy of an accepted goal with one field pushed (often just) out of its limit or
    broken: position, orientation, velocity, hit point, times, stamp or frame."""
    m = copy.deepcopy(goal)
    scale = float(rng.choice([1e-9, 1e-6, 1e-3, 0.05, 1.0, 1e6]))
    kind = int(rng.integers(7))
    if kind == 0:
        p = m.racket_pose.position
        setattr(p, 'xyz'[rng.integers(3)], getattr(p, 'xyz'[rng.integers(3)])
                + float(rng.normal()) * scale)
    elif kind == 1:
        o = m.racket_pose.orientation
        key = 'xyzw'[rng.integers(4)]
        setattr(o, key, getattr(o, key) + float(rng.normal()) * scale)
    elif kind == 2:
        v = m.racket_velocity
        v.x, v.y, v.z = (c * (1.0 + abs(float(rng.normal())) * scale) for c in (v.x, v.y, v.z))
    elif kind == 3:
        h = m.hit_point
        setattr(h, 'xyz'[rng.integers(3)], _value(rng, h.z + float(rng.normal()) * scale))
    elif kind == 4:
        t = from_time(m.hit_time) + float(rng.normal()) * min(scale, 100.0)
        m.hit_time = to_time(max(t, 0.0))
    elif kind == 5:
        m.header.stamp = to_time(max(0.0, now - float(rng.normal()) * min(scale, 100.0)))
    else:
        m.header.frame_id = str(rng.choice(['map', '', 'table ']))
    if rng.random() < 0.05:
        setattr(m.racket_velocity, 'xyz'[rng.integers(3)], float(rng.choice([math.nan,
                                                                             math.inf])))
    return m


def _check_mutants(rng, goal, ws, cfg, now, tally, examples) -> None:
    """The gate on its own: mutants of an accepted goal, gated at `now` (or a little
    after); every one it accepts must pass the oracle."""
    for _ in range(MUTANTS):
        m = _mutant(rng, goal, now)
        t = now + float(rng.uniform(0.0, 2.0 * max(ws.lead_time, 0.01)))
        tally['goals_checked'] += 1
        if gate(m, ws, t)[0] != STATUS_OK:
            continue
        tally['mutants_accepted'] += 1
        bad = violations(m, cfg, t, t)
        if bad:
            tally['violations'] += 1
            if len(examples) < EXAMPLES:
                examples.append(f'mutant of goal {goal.goal_id}: {"; ".join(bad)}')


def _episode(rng, steps: int, tally: Dict, examples: List[str], physics: Dict) -> None:
    cfg = _random_config(rng)
    try:
        ws = Workspace(**cfg)
    except ValueError:
        tally['configs_refused'] += 1
        if config_valid(cfg):
            tally['violations'] += 1
            examples.append(f'consistent limits refused: {cfg}')
        return
    if not config_valid(cfg):
        tally['violations'] += 1
        examples.append(f'inconsistent limits accepted: {cfg}')
        return
    mode = 'free' if rng.random() < 0.5 else 'fixed'
    pc = PlannerConfig(speed_mode=mode, racket_speed=min(1.5, ws.max_racket_speed),
                       max_racket_speed=ws.max_racket_speed)
    if mode not in physics:
        physics[mode] = make_planner('physics', pc)
    clock = _Clock(rng, rng.uniform(0.0, 1000.0))
    book = GoalBook(GoalConfig(lead_time=ws.lead_time, replan_period=rng.uniform(0.0, 0.05),
                               replan_distance=rng.uniform(0.0, 0.05),
                               lost_timeout=rng.uniform(0.01, 0.5)))
    planner = _MixedPlanner(rng, FuzzPlanner(rng, ws), physics[mode])
    core = PlannerCore(planner, 'fuzz', pc, ws, book, TargetSelector(), clock)
    tids = [int(rng.integers(0, 2 ** 32))]
    for _ in range(steps):
        u = rng.random()
        if u < 0.02:
            clock.t = max(0.0, clock.t - rng.uniform(0.0, 2.0))      # the clock steps back
        elif u < 0.04:
            clock.t += rng.uniform(0.0, 5.0)
        else:
            clock.t += rng.uniform(0.0, 0.02)
        now_in = clock()
        try:
            if rng.random() < 0.1:
                goals = core.poll()
            else:
                tally['inputs'] += 1
                if rng.random() < 0.1:                 # a new ball
                    tids.append(int(rng.integers(0, 2 ** 32)))
                tid = tids[-1] if rng.random() < 0.7 else tids[rng.integers(len(tids))]
                goals = core.on_prediction(_prediction(rng, ws, now_in, tid))
        except Exception as exc:   # a crash of the core: reported, never hidden
            tally['crashes'] += 1
            if len(examples) < EXAMPLES:
                examples.append(f'crash: {exc!r}')
            continue
        for goal in goals:
            tally['goals_checked'] += 1
            tally['accepted'] += goal.status == StrikeGoal.STATUS_OK
            bad = violations(goal, cfg, now_in, clock.last)
            if goal.status == StrikeGoal.STATUS_OK:
                _check_mutants(rng, goal, ws, cfg, clock.last, tally, examples)
            if bad:
                tally['violations'] += 1
                if len(examples) < EXAMPLES:
                    examples.append(f'goal {goal.goal_id}: {"; ".join(bad)}')


def run(n: int = 100_000, seed: int = 0) -> Dict:
    """Feed at least `n` generated predictions (episodes of 200 inputs, each under its
    own random limits) to the planner core; returns ``goals_checked`` (goals the core
    published), ``violations`` (goals outside their limits, plus limits configurations
    accepted though inconsistent), and beside them ``inputs``, ``accepted`` (STATUS_OK
    goals), ``crashes`` (exceptions out of the core), ``configs_refused``, ``seconds`` and
    ``examples`` (the first violations and crashes, described)."""
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f'n must be an integer >= 1, got {n!r}')
    rng = np.random.default_rng(seed)
    tally = dict(inputs=0, goals_checked=0, accepted=0, mutants_accepted=0, violations=0,
                 crashes=0, configs_refused=0)
    examples: List[str] = []
    physics: Dict[str, Planner] = {}
    t0 = time.perf_counter()
    with np.errstate(all='ignore'):
        while tally['inputs'] < n:
            _episode(rng, 200, tally, examples, physics)
    return dict(tally, seconds=round(time.perf_counter() - t0, 2), examples=examples)


def main(argv: Optional[List[str]] = None) -> int:
    """``python -m pp_racket.safety_property [N] [SEED]``: the figures of :func:`run` as JSON;
    exit 1 when there is a violation or a crash, 2 for bad arguments."""
    args = sys.argv[1:] if argv is None else argv
    try:
        n = int(args[0]) if args else 100_000
        seed = int(args[1]) if len(args) > 1 else 0
        if len(args) > 2 or n < 1:
            raise ValueError
    except ValueError:
        print('usage: python -m pp_racket.safety_property [N >= 1] [SEED]', file=sys.stderr)
        return 2
    result = run(n, seed)
    print(json.dumps(result, indent=2))
    return 1 if result['violations'] or result['crashes'] else 0


if __name__ == '__main__':
    sys.exit(main())
