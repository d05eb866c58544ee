"""The world executes strike goals: deadlines, re-planning, cancels, per-ball racket."""

import dataclasses

import numpy as np
import pytest

from pp_physics.params import RacketParams
from pp_sim.launcher import LauncherConfig
from pp_sim.referee import (judge_strike, OUTCOME_MISSED, OUTCOME_NO_GOAL, OUTCOME_RETURNED,
                            search_return_stroke)
from pp_sim.world import (ACCEPTED, Goal, GOAL_CANCELLED, GOAL_OK, KEPT, LATE, NOT_IN_PLAY,
                          RECORDED, STALE, WITHDRAWN, World, WorldConfig)

SEED = 0              # ball 0 of this seed is a no-spin serve the oracle returns quickly
CONFIG = WorldConfig(n_balls=1, first_serve=0.5)
LEAD = 0.15           # deadline = hit time - LEAD


def served_world() -> World:
    world = World(CONFIG, seed=SEED)
    world.advance(0.51)
    assert world.ball is not None and world.ball.traj_id == 0
    return world


@pytest.fixture(scope='module')
def stroke():
    """A stroke that returns ball 0 with the ball's own (randomized) racket."""
    b = served_world().ball
    cmd = search_return_stroke(b.flight, b.serve.ball, b.serve.table, b.serve.racket,
                               t_after=0.51)
    assert cmd is not None
    assert cmd.t - LEAD > 0.6, 'the deadline must lie ahead of the test goals'
    return cmd


def ok_goal(cmd, goal_id: int, lead: float = LEAD) -> Goal:
    return Goal(0, goal_id, GOAL_OK, cmd.t - lead, cmd)


def missing(cmd):
    """The same stroke 20 cm off the ball: a miss."""
    return dataclasses.replace(cmd, hit_point=tuple(np.add(cmd.hit_point, [0.0, 0.2, 0.0])))


def run_out(world: World):
    t = world.t
    while not world.done:
        t += 0.05
        world.advance(t)
        assert t < 10.0
    (verdict,) = world.verdicts
    return verdict


def test_a_goal_on_time_is_executed_with_the_balls_own_racket(stroke):
    world = served_world()
    b = world.ball
    incoming = b.flight
    assert world.receive(ok_goal(stroke, 1), 0.6) == ACCEPTED
    verdict = run_out(world)
    assert verdict.outcome == OUTCOME_RETURNED and verdict.hit, verdict.detail
    truth, _ = judge_strike(incoming, stroke, b.serve.ball, b.serve.table, b.serve.racket)
    assert np.allclose(verdict.landing_point, truth.landing_point)
    # the racket is the ball's own, not the nominal one the planners assume
    assert b.serve.racket != RacketParams()
    nominal, _ = judge_strike(incoming, stroke, b.serve.ball, b.serve.table, RacketParams())
    assert np.linalg.norm(nominal.landing_point - truth.landing_point) > 1e-3


def test_a_late_goal_is_a_miss_that_says_by_how_much(stroke):
    world = served_world()
    goal = ok_goal(stroke, 1)
    assert world.receive(goal, goal.deadline + 0.012) == LATE
    verdict = run_out(world)
    assert verdict.outcome == OUTCOME_MISSED and not verdict.hit
    assert verdict.detail == 'goal for ball 0 arrived 0.012 s after its deadline'


def test_no_goal():
    world = served_world()
    verdict = run_out(world)
    assert verdict.outcome == OUTCOME_NO_GOAL and verdict.detail == 'no goal'
    assert verdict.goal_id == -1                # no goal executed


def test_a_late_goal_leaves_the_held_one(stroke):
    world = served_world()
    assert world.receive(ok_goal(stroke, 1), 0.6) == ACCEPTED
    late = ok_goal(missing(stroke), 2)
    assert world.receive(late, late.deadline + 0.001) == LATE
    verdict = run_out(world)
    assert verdict.outcome == OUTCOME_RETURNED and verdict.goal_id == 1   # the held one


def test_a_newer_goal_replaces_and_an_older_one_is_ignored(stroke):
    world = served_world()
    assert world.receive(ok_goal(missing(stroke), 3), 0.55) == ACCEPTED
    assert world.receive(ok_goal(stroke, 4), 0.56) == ACCEPTED
    # an older goal arriving after the newer one changes nothing
    assert world.receive(ok_goal(missing(stroke), 2), 0.57) == STALE
    assert world.receive(ok_goal(missing(stroke), 4), 0.57) == STALE
    verdict = run_out(world)
    assert verdict.outcome == OUTCOME_RETURNED and verdict.goal_id == 4, verdict.detail


def test_a_cancel_withdraws_the_earlier_goals(stroke):
    world = served_world()
    assert world.receive(ok_goal(stroke, 1), 0.55) == ACCEPTED
    cancel = Goal(0, 2, GOAL_CANCELLED, 0.0, reason='ball lost')
    assert world.receive(cancel, 0.56) == WITHDRAWN
    verdict = run_out(world)
    assert verdict.outcome == OUTCOME_NO_GOAL and not verdict.hit
    assert verdict.detail == 'cancelled (goal 2: ball lost)'


def test_a_cancel_after_the_deadline_comes_too_late_to_stop_the_stroke(stroke):
    world = served_world()
    goal = ok_goal(stroke, 1)
    assert world.receive(goal, 0.55) == ACCEPTED
    assert world.receive(Goal(0, 2, GOAL_CANCELLED, 0.0), goal.deadline + 0.01) == LATE
    assert run_out(world).outcome == OUTCOME_RETURNED


@pytest.mark.parametrize('status, reason', [
    ('rejected_workspace', 'hit point z 0.05 m below the box (0.10 m)'),
    ('rejected_limits', 'racket speed 3.2 m/s above 3.0 m/s'),
    ('no_solution', 'no return over the net'),
    ('too_late', 'prediction 12 ms after the deadline'),
])
def test_a_rejected_replan_leaves_the_ok_goal_executed(stroke, status, reason):
    world = served_world()
    b = world.ball
    incoming = b.flight
    assert world.receive(ok_goal(stroke, 1), 0.55) == ACCEPTED
    rejected = Goal(0, 2, status, stroke.t - LEAD, reason=reason)
    assert world.receive(rejected, 0.56) == KEPT
    assert world.ball.goal.goal_id == 1 and world.ball.command == stroke
    # its goal id still counts: an older goal arriving after it is stale
    assert world.receive(ok_goal(missing(stroke), 2), 0.57) == STALE
    verdict = run_out(world)
    assert verdict.outcome == OUTCOME_RETURNED and verdict.hit, verdict.detail
    truth, _ = judge_strike(incoming, stroke, b.serve.ball, b.serve.table, b.serve.racket)
    assert np.allclose(verdict.landing_point, truth.landing_point)


def test_a_cancel_after_a_rejected_replan_withdraws_the_ok_goal(stroke):
    world = served_world()
    assert world.receive(ok_goal(stroke, 1), 0.55) == ACCEPTED
    assert world.receive(Goal(0, 2, 'no_solution', stroke.t - LEAD), 0.56) == KEPT
    assert world.receive(Goal(0, 3, GOAL_CANCELLED, 0.0, reason='ball lost'), 0.57) == WITHDRAWN
    assert world.ball.command is None
    verdict = run_out(world)
    assert verdict.outcome == OUTCOME_NO_GOAL and not verdict.hit
    assert verdict.detail == 'cancelled (goal 3: ball lost)'


def test_a_newer_ok_goal_after_a_rejection_replaces_the_held_one(stroke):
    world = served_world()
    assert world.receive(ok_goal(missing(stroke), 1), 0.55) == ACCEPTED
    assert world.receive(Goal(0, 2, 'rejected_limits', stroke.t - LEAD), 0.56) == KEPT
    assert world.receive(ok_goal(stroke, 3), 0.57) == ACCEPTED
    assert run_out(world).outcome == OUTCOME_RETURNED


def test_a_non_ok_goal_alone_is_recorded_as_the_reason():
    world = served_world()
    assert world.receive(Goal(0, 1, 'no_solution', 0.7), 0.55) == RECORDED
    verdict = run_out(world)
    assert verdict.outcome == OUTCOME_NO_GOAL
    assert verdict.detail == 'goal 1 not executed: no_solution'


def test_goals_for_other_balls_or_after_the_hit_are_not_in_play(stroke):
    world = served_world()
    assert world.receive(dataclasses.replace(ok_goal(stroke, 1), traj_id=5), 0.55) == NOT_IN_PLAY
    assert world.receive(ok_goal(stroke, 1), 0.55) == ACCEPTED
    world.advance(stroke.t + 0.002)
    assert world.ball.struck
    assert world.receive(ok_goal(stroke, 2), world.t) == NOT_IN_PLAY


def test_the_hit_time_bounds_a_goal_too(stroke):
    world = served_world()
    # deadline after the hit time (World.command uses the hit time itself): a goal received
    # after the hit time is late
    goal = ok_goal(stroke, 1, lead=-0.05)
    assert world.receive(goal, stroke.t + 0.02) == LATE
    assert run_out(world).detail == 'goal for ball 0 arrived 0.020 s after its hit time'


@pytest.mark.parametrize('kwargs, field', [
    ({'status': GOAL_OK, 'command': None}, 'command'),
    ({'status': GOAL_CANCELLED, 'command': 'x'}, 'command'),
    ({'status': GOAL_OK, 'deadline': float('nan')}, 'deadline'),
])
def test_malformed_goals(stroke, kwargs, field):
    args = dict(traj_id=0, goal_id=1, status=GOAL_OK, deadline=0.7, command=stroke)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        Goal(**args)


def test_racket_randomization_follows_the_launcher_switch():
    fixed = World(WorldConfig(n_balls=1, launcher=LauncherConfig(randomize=False)), seed=SEED)
    fixed.advance(0.51)
    assert fixed.ball.serve.racket == RacketParams()
    rand = served_world()
    # the racket stream is separate: the serve itself is the same with or without it
    tight = World(WorldConfig(n_balls=1, launcher=dataclasses.replace(
        LauncherConfig(), racket_spread=dataclasses.replace(
            LauncherConfig().racket_spread, restitution_rel=0.0, slip_rel=0.0))), seed=SEED)
    tight.advance(0.51)
    assert tight.ball.serve.racket == RacketParams()
    assert np.array_equal(tight.ball.flight.p, rand.ball.flight.p)
    info = rand.ball.serve.info()
    assert info['racket_k_e'] == rand.ball.serve.racket.k_e != RacketParams().k_e


def test_adopted_ids_take_the_vision_numbering_for_the_ball_in_play(stroke):
    world = World(dataclasses.replace(CONFIG, adopt_goal_ids=True, n_balls=2), seed=SEED)
    world.advance(0.51)
    # the vision calls ball 0 "7" (it split a track or missed a ball before)
    assert world.receive(dataclasses.replace(ok_goal(stroke, 1), traj_id=7), 0.55) == ACCEPTED
    # another new id while the same ball is in play (a split track) is adopted too, and
    # the goal-id order still holds across the two
    assert world.receive(dataclasses.replace(ok_goal(stroke, 1), traj_id=8), 0.56) == STALE
    assert world.ball.command is not None
    while not world.verdicts:
        world.advance(world.t + 0.01)
    assert world.verdicts[0].outcome != OUTCOME_NO_GOAL
    # id 7 belongs to ball 0: its goals are not in play for the next ball
    world.advance(world.next_launch + 0.01)
    assert world.ball is not None and world.ball.traj_id == 1
    assert world.receive(dataclasses.replace(ok_goal(stroke, 5), traj_id=7),
                         world.t) == NOT_IN_PLAY


def test_an_adopted_id_needs_a_hit_after_the_launch(stroke):
    world = World(dataclasses.replace(CONFIG, adopt_goal_ids=True), seed=SEED)
    world.advance(0.51)
    t0 = world.ball.t_launch
    old = Goal(9, 1, GOAL_OK, t0 - 0.2, dataclasses.replace(stroke, t=t0 - 0.1))
    assert world.receive(old, 0.55) == NOT_IN_PLAY
    assert world.receive(Goal(10, 2, GOAL_CANCELLED, t0 - 0.1), 0.55) == NOT_IN_PLAY
