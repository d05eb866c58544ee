"""Goal bookkeeping: goal ids, re-plan rate limit, deadline, withdrawal and loss."""

import pytest

from pp_msgs.msg import StrikeGoal
from pp_racket.base import StrikeRequest
from pp_racket.goals import (ACTION_CANCEL, ACTION_NONE, ACTION_PLAN, ACTION_TOO_LATE,
                             FIRST_GOAL_HELD, GoalBook, GoalConfig)

OK = StrikeGoal.STATUS_OK
CONFIG = GoalConfig(lead_time=0.1, replan_period=0.02, replan_distance=0.01,
                    lost_timeout=0.05, forget_after=1.0, max_trajectories=4)


def request(t_hit=1.0, y=0.0, target=(2.1, 0.0, 0.0)):
    return StrikeRequest(hit_point=(0.4, y, 0.2), ball_velocity=(-4.0, 0.0, 1.0),
                         target=target, t_hit=t_hit)


def plan_and_send(book, tid, now, stamp, req, status=OK):
    a = book.on_prediction(tid, now, stamp, req)
    assert a.kind == ACTION_PLAN, a
    return book.sent(tid, status, now, req)


def test_goal_config_refuses_bad_values():
    with pytest.raises(ValueError, match='replan_period'):
        GoalConfig(replan_period=-1.0)
    with pytest.raises(ValueError, match='max_trajectories'):
        GoalConfig(max_trajectories=0)


def test_first_prediction_plans_and_goal_ids_increase_over_all_trajectories():
    book = GoalBook(CONFIG)
    assert plan_and_send(book, 0, 0.50, 0.50, request()) == 1
    assert plan_and_send(book, 1, 0.50, 0.50, request()) == 2
    assert plan_and_send(book, 0, 0.60, 0.60, request()) == 3
    assert book.last_status(0) == OK


def test_replans_are_rate_limited_unless_the_hit_point_or_target_moves():
    book = GoalBook(CONFIG)
    plan_and_send(book, 0, 0.500, 0.500, request())
    a = book.on_prediction(0, 0.505, 0.505, request(y=0.005))
    assert a.kind == ACTION_NONE and 'rate' in a.reason
    a = book.on_prediction(0, 0.510, 0.510, request(y=0.02))       # moved 2 cm: at once
    assert a.kind == ACTION_PLAN and a.request.hit_point[1] == 0.02
    book.sent(0, OK, 0.510, a.request)
    a = book.on_prediction(0, 0.512, 0.512, request(y=0.02, target=(2.5, 0.5, 0.0)))
    assert a.kind == ACTION_PLAN                                    # new target: at once
    book.sent(0, OK, 0.512, a.request)
    assert book.on_prediction(0, 0.520, 0.520, a.request).kind == ACTION_NONE
    assert book.on_prediction(0, 0.533, 0.533, a.request).kind == ACTION_PLAN  # 21 ms on


def test_an_older_or_repeated_prediction_is_ignored():
    book = GoalBook(CONFIG)
    plan_and_send(book, 0, 0.5, 0.5, request())
    for stamp in (0.5, 0.4):
        a = book.on_prediction(0, 0.6, stamp, request(y=0.1))
        assert a.kind == ACTION_NONE and 'not newer' in a.reason


def test_after_the_deadline_an_ok_goal_stands_and_no_goal_gives_too_late_once():
    book = GoalBook(CONFIG)
    plan_and_send(book, 0, 0.5, 0.5, request(t_hit=1.0))
    a = book.on_prediction(0, 0.95, 0.95, request(t_hit=1.0, y=0.1))   # moved, but late
    assert a.kind == ACTION_NONE and 'settled' in a.reason
    # after the hit the predictions may follow the returned ball: a 'strike' ahead again,
    # or none; the ball is settled and none of them plans or cancels
    assert book.on_prediction(0, 1.05, 1.05, request(t_hit=1.4)).kind == ACTION_NONE
    assert book.on_prediction(0, 1.06, 1.06, None).kind == ACTION_NONE
    assert book.poll(1.2) == []
    # a ball first predicted after its deadline, and one whose goals were all rejected
    a = book.on_prediction(1, 0.95, 0.95, request(t_hit=1.0))
    assert a.kind == ACTION_TOO_LATE and '50 ms after the deadline' in a.reason
    book.sent(1, StrikeGoal.STATUS_TOO_LATE, 0.95, a.request)
    assert book.on_prediction(1, 0.96, 0.96, request(t_hit=1.0)).kind == ACTION_NONE
    plan_and_send(book, 2, 0.5, 0.5, request(), StrikeGoal.STATUS_REJECTED_WORKSPACE)
    assert book.on_prediction(2, 0.91, 0.91, request()).kind == ACTION_TOO_LATE


def test_an_ok_goal_stands_through_rejected_replans_until_a_cancel():
    # a rejected re-plan replaces nothing at the driver (pp_msgs/StrikeGoal): the OK goal
    # is still out, so the ball settles at the deadline without a too-late goal ...
    book = GoalBook(CONFIG)
    plan_and_send(book, 0, 0.50, 0.50, request(t_hit=1.0))
    plan_and_send(book, 0, 0.53, 0.53, request(t_hit=1.0, y=0.1), StrikeGoal.STATUS_NO_SOLUTION)
    a = book.on_prediction(0, 0.95, 0.95, request(t_hit=1.0))
    assert a.kind == ACTION_NONE and 'settled' in a.reason
    # ... and a lost ball or a withdrawn prediction still cancels it
    plan_and_send(book, 1, 0.50, 0.50, request(t_hit=1.0))
    plan_and_send(book, 1, 0.81, 0.81, request(t_hit=1.0, y=0.1),
                  StrikeGoal.STATUS_REJECTED_LIMITS)
    (lost,) = book.poll(0.87)
    assert lost.kind == ACTION_CANCEL and lost.trajectory_id == 1 and 'lost' in lost.reason
    book.sent(1, StrikeGoal.STATUS_CANCELLED, 0.87)
    assert book.poll(0.88) == []
    plan_and_send(book, 2, 0.50, 0.50, request(t_hit=1.0))
    plan_and_send(book, 2, 0.53, 0.53, request(t_hit=1.0, y=0.1),
                  StrikeGoal.STATUS_REJECTED_WORKSPACE)
    a = book.on_prediction(2, 0.54, 0.54, None)
    assert a.kind == ACTION_CANCEL and 'withdrawn' in a.reason


def test_a_too_late_replan_with_an_earlier_hit_leaves_the_ok_goals_deadline():
    # an OK goal for a hit at 1.0 s; a re-plan says the hit comes at 0.65 s, whose deadline
    # (0.55 s) has passed: too late, and the OK goal (deadline 0.9 s) still stands, so a
    # lost ball is cancelled and a later prediction is re-planned as before
    book = GoalBook(CONFIG)
    plan_and_send(book, 0, 0.50, 0.50, request(t_hit=1.0))
    a = book.on_prediction(0, 0.60, 0.60, request(t_hit=0.65))
    assert a.kind == ACTION_TOO_LATE
    book.sent(0, StrikeGoal.STATUS_TOO_LATE, 0.60, a.request)
    (lost,) = book.poll(0.66)
    assert lost.kind == ACTION_CANCEL and 'lost' in lost.reason
    book2 = GoalBook(CONFIG)
    plan_and_send(book2, 0, 0.50, 0.50, request(t_hit=1.0))
    a = book2.on_prediction(0, 0.60, 0.60, request(t_hit=0.65))
    book2.sent(0, StrikeGoal.STATUS_TOO_LATE, 0.60, a.request)
    assert book2.on_prediction(0, 0.62, 0.62, request(t_hit=1.0, y=0.1)).kind == ACTION_PLAN


def test_a_withdrawn_prediction_cancels_once_and_a_new_one_plans_again():
    book = GoalBook(CONFIG)
    plan_and_send(book, 0, 0.5, 0.5, request())
    a = book.on_prediction(0, 0.51, 0.51, None)
    assert a.kind == ACTION_CANCEL and 'withdrawn' in a.reason
    assert book.sent(0, StrikeGoal.STATUS_CANCELLED, 0.51) == 2
    assert book.on_prediction(0, 0.52, 0.52, None).kind == ACTION_NONE
    # no goal out: nothing to withdraw
    assert book.on_prediction(5, 0.52, 0.52, None).kind == ACTION_NONE
    # after the deadline the goal has settled: a withdrawal no longer cancels it
    plan_and_send(book, 6, 0.5, 0.5, request(t_hit=1.0))
    assert book.on_prediction(6, 0.91, 0.91, None).kind == ACTION_NONE
    # the prediction comes back: planned at once (no rate limit after a cancel)
    assert book.on_prediction(0, 0.525, 0.525, request()).kind == ACTION_PLAN


def test_a_lost_ball_is_cancelled_once_before_its_deadline():
    book = GoalBook(CONFIG)
    plan_and_send(book, 0, 0.50, 0.50, request(t_hit=1.0))
    plan_and_send(book, 1, 0.40, 0.40, request(t_hit=0.62))
    assert book.poll(0.54) == []               # 0 seen 40 ms ago; 1's deadline has passed
    lost = book.poll(0.56)
    assert [(a.kind, a.trajectory_id) for a in lost] == [(ACTION_CANCEL, 0)]
    assert 'lost' in lost[0].reason
    book.sent(0, StrikeGoal.STATUS_CANCELLED, 0.56)
    assert book.poll(0.6) == []


def test_memory_is_bounded_by_count_and_age():
    book = GoalBook(CONFIG)
    for tid in range(10):
        plan_and_send(book, tid, 0.5, 0.5, request(t_hit=1.0))
    assert len(book) == 4 and sorted(book.balls) == [6, 7, 8, 9]
    book.on_prediction(20, 2.5, 2.5, request(t_hit=3.0))   # 1 s after the others' hits
    assert sorted(book.balls) == [20]


def test_sent_refuses_an_unknown_status():
    with pytest.raises(ValueError, match='status'):
        GoalBook(CONFIG).sent(0, 99, 0.0)


SEND = GoalConfig(lead_time=0.1, send_sigma=0.02, send_margin=0.02, replan_period=0.02,
                  lost_timeout=0.05)


@pytest.mark.parametrize('sigma', [None, 0.0, 0.02])
def test_a_first_goal_goes_out_at_once_when_the_strike_is_sure_or_its_sigma_unknown(sigma):
    book = GoalBook(SEND)
    a = book.on_prediction(0, 0.5, 0.5, request(t_hit=1.0), sigma)
    assert a.kind == ACTION_PLAN, a


def test_an_unsure_first_goal_is_held_until_sure_then_replans_as_before():
    book = GoalBook(SEND)
    a = book.on_prediction(0, 0.50, 0.50, request(t_hit=1.0), 0.05)
    assert a.kind == ACTION_NONE and a.reason.startswith(FIRST_GOAL_HELD), a
    assert '50 mm' in a.reason and '0.880 s' in a.reason      # send_by = 1.0 - 0.1 - 0.02
    assert book.poll(0.52) == []                               # not its last moment yet
    a = book.on_prediction(0, 0.54, 0.54, request(t_hit=1.0), 0.019)
    assert a.kind == ACTION_PLAN                               # sure: at once
    book.sent(0, OK, 0.54, a.request)
    # from then on the covariance holds nothing back: the re-plan rules alone apply
    assert book.on_prediction(0, 0.55, 0.55, request(t_hit=1.0), 0.5).kind == ACTION_NONE
    a = book.on_prediction(0, 0.57, 0.57, request(t_hit=1.0), 0.5)
    assert a.kind == ACTION_PLAN and a.reason == ''


def test_an_unsure_first_goal_goes_out_at_its_last_moment():
    book = GoalBook(SEND)
    for now in (0.80, 0.85, 0.87):
        a = book.on_prediction(0, now, now, request(t_hit=1.0), 0.05)
        assert a.kind == ACTION_NONE and a.reason.startswith(FIRST_GOAL_HELD)
    # the next prediction at or past send_by (0.88 s) plans, however unsure
    a = book.on_prediction(0, 0.881, 0.881, request(t_hit=1.0), 0.05)
    assert a.kind == ACTION_PLAN
    # without a prediction, the poll plans the held request inside [send_by, deadline]
    book = GoalBook(SEND)
    book.on_prediction(1, 0.87, 0.87, request(t_hit=1.0, y=0.1), 0.05)
    assert book.poll(0.879) == []
    (a,) = book.poll(0.885)
    assert a.kind == ACTION_PLAN and a.trajectory_id == 1 and a.request.hit_point[1] == 0.1
    assert 'last moment' in a.reason
    book.sent(1, OK, 0.885, a.request)
    assert book.poll(0.89) == []                               # once only
    assert book.on_prediction(1, 0.89, 0.89, request(t_hit=1.0, y=0.1), 0.05).kind == \
        ACTION_NONE                                            # rate limited as any re-plan


def test_a_held_first_goal_is_not_planned_by_the_poll_once_lost_or_past_the_deadline():
    book = GoalBook(SEND)
    book.on_prediction(0, 0.80, 0.80, request(t_hit=1.0), 0.05)
    assert book.poll(0.885) == []                  # no prediction for 85 ms: lost_timeout
    book = GoalBook(SEND)
    book.on_prediction(0, 0.87, 0.87, request(t_hit=1.0), 0.05)
    assert book.poll(0.901) == []                  # past the deadline: too late to plan
    a = book.on_prediction(0, 0.905, 0.905, request(t_hit=1.0), 0.05)
    assert a.kind == ACTION_TOO_LATE


def test_a_held_first_goal_whose_prediction_is_withdrawn_is_never_planned():
    book = GoalBook(SEND)
    book.on_prediction(0, 0.85, 0.85, request(t_hit=1.0), 0.05)
    a = book.on_prediction(0, 0.86, 0.86, None)
    assert a.kind == ACTION_NONE                   # no goal was out: nothing to cancel
    assert book.poll(0.885) == []


def test_goal_config_refuses_a_bad_send_bound():
    for key in ('send_sigma', 'send_margin'):
        with pytest.raises(ValueError, match=key):
            GoalConfig(**{key: -0.01})
