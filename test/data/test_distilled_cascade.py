"""The distilled cascade against the simulated world: the shipped model on 24 balls x 9
targets (nominal racket), and its teacher data (pp_bringup.distill_data) on a small set."""

import numpy as np

from pp_bringup import distill_data
from pp_bringup.strike_balls import execute, incoming_balls, true_request
from pp_common import seeds
from pp_racket.base import NoSolution, PlannerConfig, SPEED_FREE
from pp_racket.registry import make_planner
from pp_sim.referee import OUTCOME_RETURNED

#: paper 004's 3x3 grid of the opponent's half (pp_bench.racket.GRID9)
GRID9 = [(x, y) for x in (1.5983, 2.0550, 2.5117) for y in (0.5083, 0.0, -0.5083)]


def _grid_errors(planner, balls, config, return_ball=None):
    """Landing errors [m] of `planner` on every (ball, grid target), and the failures."""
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


def test_teacher_rows_are_the_teachers_plans(tmp_path):
    data = distill_data.generate(3, 9001, targets_per_ball=3, predicted_share=1.0)
    assert data.info['balls'] == 12 and len(data) == data.info['rows'] > 0
    teacher = distill_data.teacher()
    true_rows = np.nonzero(~data.predicted)[0]
    for i in true_rows[:6]:
        plan = teacher.plan(data.request(i))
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
        assert not np.allclose(data.x[twin[0]], data.x[i])
    # targets inside the opponent's half less the margin
    t = data.targets
    assert np.all(t[:, 0] >= 1.37 + 0.05 - 1e-9) and np.all(np.abs(t[:, 1]) <= 0.7625 - 0.05)
    # the file keeps the arrays; the balls are drawn again, the same
    back = distill_data.load(distill_data.save(data, tmp_path / 'd.npz'))
    assert np.array_equal(back.x, data.x) and back.info == data.info and back.balls is None
    again = distill_data.with_balls(back).balls
    assert [b.t_hit for b in again] == [b.t_hit for b in data.balls]


def test_executed_errors_score_the_teacher_near_zero_on_its_own_rows():
    data = distill_data.generate(2, 9002, targets_per_ball=2)
    err = distill_data.executed_errors(distill_data.teacher(), data)
    assert np.all(np.isfinite(err)) and np.median(err) < 0.03, err
