"""The distilled cascade against the simulated world: the shipped model on 24 balls x 9
targets (the nominal racket, and rackets inside its training range, told to it), and its
teacher data (pp_bringup.distill_data) on a small set."""

import numpy as np
import pytest

from pp_bringup import distill_data
from pp_bringup.strike_balls import execute, incoming_balls, true_request
from pp_common import seeds
from pp_physics.params import RACKET_PRESETS, RacketParams
from pp_racket.base import NoSolution, PlannerConfig, SPEED_FREE
from pp_racket.distilled import RACKET_RANGE
from pp_racket.registry import make_planner
from pp_sim.referee import OUTCOME_RETURNED

#: paper 004's 3x3 grid of the opponent's half (pp_bench.racket.GRID9)
GRID9 = [(x, y) for x in (1.5983, 2.0550, 2.5117) for y in (0.5083, 0.0, -0.5083)]


def _grid_errors(planner, balls, config, return_ball=None):
    """Landing errors [m] of `planner` on every (ball, grid target), and the failures; the
    plans executed with config.racket (pp_sim.referee.judge_strike)."""
    errors, failed = [], []
    for tx, ty in GRID9:
        target = np.array([tx, ty, 0.0])
        for k, ball in enumerate(balls):
            req = true_request(ball, target)
            try:
                plan = planner.plan(req)
            except NoSolution as exc:
                failed.append((k, tx, ty, str(exc)))
                continue
            v = execute(ball, req, plan, target, config.racket, return_ball)
            if v.outcome != OUTCOME_RETURNED or v.landing_point is None:
                failed.append((k, tx, ty, v.detail))
                continue
            errors.append(float(np.hypot(v.landing_point[0] - tx, v.landing_point[1] - ty)))
    return np.array(errors), failed


def test_the_shipped_distilled_cascade_lands_every_ball_of_the_grid():
    """24 balls x 9 targets, nominal racket. In the planners' model (the return flies with
    the nominal ball coefficients too) every ball lands, under 40 mm from its target on
    average; in the simulated world (the ball's own drag and Magnus) every ball lands, as
    near as the teacher's plans land (within 1.2 times its mean error)."""
    config = PlannerConfig(speed_mode=SPEED_FREE)
    planner = make_planner('cascade', config)
    balls = incoming_balls(6, seeds.RACKET_BENCH)        # 24 balls, 6 per spin class
    errors, failed = _grid_errors(planner, balls, config, return_ball=config.ball)
    assert not failed, failed[:5]
    assert len(errors) == 24 * 9 and errors.mean() < 0.040, errors.mean()
    world, failed = _grid_errors(planner, balls, config)
    assert not failed, failed[:5]
    teacher, _ = _grid_errors(distill_data.teacher(), balls, config)
    assert world.mean() <= 1.2 * teacher.mean(), (world.mean(), teacher.mean())


#: rackets inside the training range (pp_racket.distilled.RACKET_RANGE), k_w tied to k_v
RACKETS = {'worn': RACKET_PRESETS['worn'],
           'lively': RacketParams(k_e=0.86, k_v=0.32, k_w=1200.0, k_e_slope=0.005),
           'dead': RacketParams(k_e=0.66, k_v=0.58, k_w=2175.0, k_e_slope=-0.02)}


@pytest.mark.parametrize('name', sorted(RACKETS))
def test_told_its_racket_the_cascade_lands_near_the_target(name):
    """24 balls x 9 targets struck with a racket other than the nominal one, the cascade
    told it (PlannerConfig.racket): in the planners' model every ball lands, under 40 mm
    from its target on average, as the teacher told the same racket would within 1.2 times
    its mean error in the simulated world; told the nominal racket instead, it lands
    farther."""
    racket = RACKETS[name]
    for key, (lo, hi) in RACKET_RANGE.items():
        assert lo <= getattr(racket, key) <= hi, key
    config = PlannerConfig(speed_mode=SPEED_FREE, racket=racket)
    planner = make_planner('cascade', config)
    balls = incoming_balls(6, seeds.RACKET_BENCH)
    errors, failed = _grid_errors(planner, balls, config, return_ball=config.ball)
    assert not failed, failed[:5]
    assert errors.mean() < 0.040, errors.mean()
    world, failed = _grid_errors(planner, balls, config)
    assert not failed, failed[:5]
    teacher, _ = _grid_errors(distill_data.teacher(racket), balls, config)
    assert world.mean() <= 1.2 * teacher.mean(), (world.mean(), teacher.mean())
    # told the nominal racket, struck with this one
    untold, failed = _grid_errors(make_planner('cascade', PlannerConfig(speed_mode=SPEED_FREE)),
                                  balls, config, return_ball=config.ball)
    assert len(failed) > 0 or untold.mean() > 2.0 * errors.mean(), (untold.mean(),
                                                                    errors.mean())


def test_teacher_rows_are_the_teachers_plans(tmp_path):
    data = distill_data.generate(3, 9001, targets_per_ball=3, predicted_share=1.0)
    assert data.info['balls'] == 12 and len(data) == data.info['rows'] > 0
    true_rows = np.nonzero(~data.predicted)[0]
    # each row has its own racket, drawn over the training range
    assert data.racket.shape == (len(data), 3) and len(np.unique(data.racket[:, 0])) > 10
    for k, (lo, hi) in enumerate(RACKET_RANGE[key] for key in ('k_e', 'k_v', 'k_e_slope')):
        assert np.all((lo <= data.racket[:, k]) & (data.racket[:, k] <= hi))
    r = data.racket_params(0)
    assert r.k_w == 1500.0 * r.k_v / 0.4 and data.plan_inputs().shape == (len(data), 14)
    for i in true_rows[:6]:
        plan = distill_data.teacher(data.racket_params(i)).plan(data.request(i))
        want = [*plan.outgoing_velocity, plan.flight_time, plan.apex_height]
        assert np.allclose(data.y[i], want, atol=1e-12)
        assert data.y[i, 4] <= PlannerConfig().max_apex_height
    # a predicted row: the label of its ball and target's true row, other inputs
    pred = np.nonzero(data.predicted)[0]
    assert len(pred) > 0
    for i in pred[:6]:
        twin = [j for j in true_rows if data.ball[j] == data.ball[i]
                and np.array_equal(data.targets[j], data.targets[i])]
        assert len(twin) == 1 and np.array_equal(data.y[twin[0]], data.y[i])
        assert np.array_equal(data.racket[twin[0]], data.racket[i])
        assert not np.allclose(data.x[twin[0]], data.x[i])
    # targets inside the opponent's half less the margin
    t = data.targets
    assert np.all(t[:, 0] >= 1.37 + 0.05 - 1e-9) and np.all(np.abs(t[:, 1]) <= 0.7625 - 0.05)
    # the file keeps the arrays; the balls are drawn again, the same
    back = distill_data.load(distill_data.save(data, tmp_path / 'd.npz'))
    assert np.array_equal(back.x, data.x) and back.info == data.info and back.balls is None
    assert np.array_equal(back.racket, data.racket)
    again = distill_data.with_balls(back).balls
    assert [b.t_hit for b in again] == [b.t_hit for b in data.balls]


def test_executed_errors_score_the_teacher_near_zero_on_its_own_rows():
    """Each row struck with its own racket, the teacher told it: on target in its own model
    (the nominal ball), a few cm off in the simulated world (where a ball may miss); told
    the nominal racket instead, farther."""
    data = distill_data.generate(2, 9002, targets_per_ball=4)
    err = distill_data.executed_errors(distill_data.teacher, data, in_model=True)
    assert np.all(np.isfinite(err)) and np.max(err) < 0.005, err
    err = distill_data.executed_errors(distill_data.teacher, data)
    assert np.isfinite(err).mean() >= 0.9 and np.median(err) < 0.06, err
    nominal = RACKET_PRESETS['nominal']
    untold = distill_data.executed_errors(distill_data.teacher, data, in_model=True,
                                          told=nominal)
    assert np.median(untold) > 0.02, untold
