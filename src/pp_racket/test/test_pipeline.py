"""The planner node's core: predictions to gated goals, stale predictions refused."""

import math

import numpy as np
import pytest

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import PredictedTrajectory, StrikeGoal
from pp_physics.contacts import racket_normal_from_angles
from pp_racket.base import NoSolution, Planner, PlannerConfig, RacketPlan
from pp_racket.goals import GoalBook, GoalConfig
from pp_racket.pipeline import PlannerCore, SPIN_COUNTS
from pp_racket.registry import make_planner
from pp_racket.targets import TargetSelector
from pp_racket.workspace import Workspace

WS = Workspace()


class Clock:
    """The core's clock [s]; `step` is added at every read (time passing as it plans)."""

    def __init__(self, t=100.0, step=0.0):
        self.t, self.step = t, step

    def __call__(self):
        self.t += self.step
        return self.t


class Fixed(Planner):
    """Answers every request with one plan, or raises one error; may take time."""

    name = 'fixed'

    def __init__(self, plan=None, error=None, clock=None, takes=0.0):
        self.plan_, self.error, self.clock, self.takes = plan, error, clock, takes

    def plan(self, request):
        if self.clock is not None:
            self.clock.t += self.takes
        if self.error is not None:
            raise self.error
        return self.plan_


def _plan(alpha_deg=0.0, beta_deg=-10.0, speed=2.0):
    n = racket_normal_from_angles(math.radians(alpha_deg), math.radians(beta_deg))
    return RacketPlan(normal=n, racket_velocity=speed * n)


def _core(planner, clock, ws=WS, **kw):
    book = GoalBook(GoalConfig(lead_time=ws.lead_time, replan_period=0.0, lost_timeout=0.25))
    return PlannerCore(planner, 'fixed', PlannerConfig(), ws, book, TargetSelector(), clock,
                       **kw)


def _prediction(tid, stamp, ahead=0.5, hit=(0.4, 0.1, 0.25), valid=True, spin=None):
    msg = PredictedTrajectory(trajectory_id=tid, predictor='test')
    if spin is not None:
        msg.strike_spin_valid = True
        msg.strike_spin.x, msg.strike_spin.y, msg.strike_spin.z = spin
    msg.header.frame_id = 'table'
    msg.header.stamp = to_time(stamp)
    msg.strike_valid = valid
    msg.strike_time = to_time(stamp + ahead)
    msg.strike_point.x, msg.strike_point.y, msg.strike_point.z = hit
    msg.strike_velocity.x, msg.strike_velocity.z = -4.0, 1.0
    return msg


def test_a_fresh_prediction_gives_one_ok_goal_with_its_exact_stamp():
    clock = Clock(1797335175.704816896)
    core = _core(Fixed(_plan()), clock)
    msg = _prediction(3, clock.t - 0.01)
    msg.header.stamp.nanosec += 1                 # a stamp a double cannot hold exactly
    (goal,) = core.on_prediction(msg)
    assert goal.status == StrikeGoal.STATUS_OK, goal.reason
    assert (goal.header.stamp.sec, goal.header.stamp.nanosec) == \
        (msg.header.stamp.sec, msg.header.stamp.nanosec)
    assert goal.trajectory_id == 3 and goal.goal_id == 1 and goal.planner == 'fixed'


def test_stale_predictions_make_no_goal_and_the_goal_out_is_cancelled():
    """The predictor killed: its late backlog plans nothing, the goal out is withdrawn."""
    clock = Clock()
    refusals = []
    core = _core(Fixed(_plan()), clock, on_refusal=lambda what, why: refusals.append(what))
    (goal,) = core.on_prediction(_prediction(1, clock.t, ahead=0.8))
    assert goal.status == StrikeGoal.STATUS_OK
    clock.t += 0.1
    assert core.poll() == []
    clock.t += 0.2                         # 0.3 s after the last fresh prediction
    assert core.on_prediction(_prediction(1, clock.t - 0.26, ahead=0.8)) == []  # a backlog
    assert core.on_prediction(_prediction(2, clock.t + 0.3)) == []           # the future
    assert refusals == ['prediction stale', 'prediction from the future']
    (cancel,) = core.poll()
    assert cancel.status == StrikeGoal.STATUS_CANCELLED and 'ball lost' in cancel.reason
    assert from_time(cancel.header.stamp) < from_time(goal.deadline)
    clock.t += 1.0
    assert core.poll() == [] and core.counts['prediction stale'] == 1


def test_a_clock_other_than_the_stamps_is_named_in_the_reason():
    reasons = []
    core = _core(Fixed(_plan()), Clock(1.8e9), on_refusal=lambda what, why: reasons.append(why))
    assert core.on_prediction(_prediction(1, 50.0)) == []
    assert 'use_sim_time' in reasons[0]


def test_a_plan_outside_the_limits_goes_out_rejected():
    core = _core(Fixed(_plan(speed=9.0)), Clock())
    (goal,) = core.on_prediction(_prediction(1, 100.0))
    assert goal.status == StrikeGoal.STATUS_REJECTED_LIMITS and 'racket speed' in goal.reason
    assert goal.racket_velocity.x == 0.0          # no pose or velocity on a rejected goal


def test_a_slow_plan_is_gated_on_the_clock_after_it():
    """The workspace check passes at arrival; the gate, on the clock read again after the
    plan, finds the deadline passed (too late) or the prediction stale (no goal)."""
    clock = Clock()
    core = _core(Fixed(_plan(), clock=clock, takes=0.2), clock)
    (goal,) = core.on_prediction(_prediction(1, 100.0, ahead=0.25))
    assert goal.status == StrikeGoal.STATUS_TOO_LATE and goal.reason.startswith('safety gate')
    assert core.counts['goal refused by the safety gate'] == 1
    core = _core(Fixed(_plan(), clock=clock, takes=0.3), clock)
    assert core.on_prediction(_prediction(2, clock.t, ahead=1.0)) == []
    assert core.counts['goal stale'] == 1


def test_planner_faults_and_malformed_plans_never_escape():
    bad = _plan()
    object.__setattr__(bad, 'normal', np.array([math.nan, 0.0, 1.0]))
    for planner in (Fixed(error=RuntimeError('boom')), Fixed(bad),
                    Fixed(error=NoSolution('none'))):
        core = _core(planner, Clock())
        (goal,) = core.on_prediction(_prediction(1, 100.0))
        assert goal.status == StrikeGoal.STATUS_NO_SOLUTION, goal.reason


def test_bad_predictions_are_counted_and_skipped():
    core = _core(Fixed(_plan()), Clock())
    nan = _prediction(1, 100.0)
    nan.strike_point.y = math.nan
    other = _prediction(2, 100.0)
    other.header.frame_id = 'map'
    assert core.on_prediction(nan) == [] and core.on_prediction(other) == []
    assert core.counts['prediction rejected'] == 2
    assert core.on_prediction(_prediction(3, 100.0))[0].status == StrikeGoal.STATUS_OK


def test_the_physics_planner_behind_the_core():
    core = _core(make_planner('physics', PlannerConfig(speed_mode='free')), Clock())
    (goal,) = core.on_prediction(_prediction(1, 100.0, hit=(0.4, 0.1, 0.3)))
    assert goal.status == StrikeGoal.STATUS_OK, goal.reason
    v = goal.racket_velocity
    assert 0.0 < math.sqrt(v.x ** 2 + v.y ** 2 + v.z ** 2) <= WS.max_racket_speed


class Recorder(Planner):
    """Plans :func:`_plan` and keeps every request it was given."""

    name = 'recorder'

    def __init__(self):
        self.requests = []

    def plan(self, request):
        self.requests.append(request)
        return _plan()


def test_the_core_plans_with_the_predictions_spin_and_counts_the_source():
    planner = Recorder()
    core = _core(planner, Clock())
    assert core.spin_source == 'auto' and core.spin_used is None
    (goal,) = core.on_prediction(_prediction(1, 100.0, spin=(0.0, -150.0, 10.0)))
    assert goal.status == StrikeGoal.STATUS_OK and goal.reason == ''
    assert planner.requests[-1].ball_spin.tolist() == [0.0, -150.0, 10.0]
    assert core.spin_used == 'prediction' and core.counts['spin_prediction'] == 1
    # no spin in the prediction and no velocities to estimate from: unknown
    core.on_prediction(_prediction(2, 100.0))
    assert planner.requests[-1].ball_spin is None and core.spin_used == 'none'
    # the source replaced between calls: the estimate only, never the prediction's
    core.spin_source = 'estimate'
    core.on_prediction(_prediction(3, 100.0, spin=(0.0, -150.0, 10.0)))
    assert planner.requests[-1].ball_spin is None and core.spin_used == 'none'
    assert (core.counts['spin_prediction'], core.counts['spin_none']) == (1, 2)
    # a prediction that plans nothing (repeated stamp) counts no spin
    assert core.on_prediction(_prediction(3, 100.0, spin=(0.0, -150.0, 10.0))) == []
    assert sum(core.counts[k] for k in SPIN_COUNTS.values()) == len(planner.requests) == 3


def test_a_bad_spin_source_is_refused_and_a_bad_spin_rejected():
    with pytest.raises(ValueError, match='spin_source'):
        _core(Recorder(), Clock(), spin_source='maybe')
    said = []
    core = _core(Recorder(), Clock(), on_refusal=lambda what, reason: said.append(reason))
    assert core.on_prediction(_prediction(1, 100.0, spin=(0.0, math.nan, 0.0))) == []
    assert core.counts['prediction rejected'] == 1 and not core.spin_used
    assert said[0].startswith('strike_spin is not finite')


def _with_sigma(msg, sigma):
    msg.strike_point_covariance = list(np.diag([1e-6, sigma ** 2, (sigma / 2) ** 2]).ravel())
    return msg


def test_an_unsure_first_goal_is_held_then_sent_by_the_poll_before_its_deadline():
    clock = Clock()
    ws = Workspace()
    book = GoalBook(GoalConfig(lead_time=ws.lead_time, send_sigma=0.02, send_margin=0.02,
                               replan_period=0.0, lost_timeout=0.25))
    core = PlannerCore(Fixed(_plan()), 'fixed', PlannerConfig(), ws, book, TargetSelector(),
                       clock)
    t_hit = clock.t + 0.3
    assert core.on_prediction(_with_sigma(_prediction(1, clock.t, ahead=0.3), 0.05)) == []
    clock.t += 0.1
    assert core.on_prediction(_with_sigma(_prediction(1, clock.t, ahead=t_hit - clock.t),
                                          0.04)) == []
    assert core.counts['first_goal_held'] == 1                # once per ball
    assert core.poll() == []
    clock.t = t_hit - ws.lead_time - 0.015                     # inside its last moment
    (goal,) = core.poll()
    assert goal.status == StrikeGoal.STATUS_OK, goal.reason
    assert from_time(goal.header.stamp) == pytest.approx(clock.t)
    assert from_time(goal.deadline) > clock.t
    assert core.counts['first_goal_last_moment'] == 1
    # a sure prediction of another ball goes out at once
    (goal2,) = core.on_prediction(_with_sigma(_prediction(2, clock.t, ahead=0.5), 0.01))
    assert goal2.status == StrikeGoal.STATUS_OK and goal2.trajectory_id == 2


def test_a_malformed_strike_covariance_is_refused():
    clock = Clock()
    core = _core(Fixed(_plan()), clock)
    msg = _prediction(1, clock.t)
    msg.strike_point_covariance = [1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    assert core.on_prediction(msg) == []
    assert core.counts['prediction rejected'] == 1
