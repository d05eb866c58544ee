"""The last gate before publishing (pp_racket.safety.gate) and the limits it reads."""

import copy
import math

import numpy as np
import pytest

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import StrikeGoal
from pp_physics.contacts import racket_normal_from_angles
from pp_racket.adapters import goal_to_msg
from pp_racket.base import PlannerConfig, RacketPlan, StrikeRequest
from pp_racket.safety import gate
from pp_racket.workspace import (STATUS_OK, STATUS_REJECTED_LIMITS, STATUS_REJECTED_WORKSPACE,
                                 STATUS_STALE, STATUS_TOO_LATE, Workspace)

WS = Workspace()
NOW = 100.0


def _goal(hit=(0.4, 0.1, 0.25), alpha_deg=5.0, beta_deg=-10.0, speed=2.0, t_hit=NOW + 0.5,
          stamp=NOW - 0.01) -> StrikeGoal:
    n = racket_normal_from_angles(math.radians(alpha_deg), math.radians(beta_deg))
    req = StrikeRequest(hit_point=hit, ball_velocity=(-4.0, 0.0, 1.0), target=(2.0, 0.0, 0.0),
                        t_hit=t_hit)
    plan = RacketPlan(normal=n, racket_velocity=speed * n)
    return goal_to_msg(stamp, 'table', 7, 3, 'physics', StrikeGoal.STATUS_OK, '', req, plan,
                       WS.lead_time, 0.02)


def _edit(goal, fn):
    g = copy.deepcopy(goal)
    fn(g)
    return g


def test_a_goal_inside_every_limit_passes():
    assert gate(_goal(), WS, NOW) == (STATUS_OK, '')
    # on the limits themselves
    assert gate(_goal(speed=WS.max_racket_speed), WS, NOW)[0] == STATUS_OK
    assert gate(_goal(t_hit=NOW + WS.lead_time + 1e-3), WS, NOW)[0] == STATUS_OK


def _set(obj, **values):
    for k, v in values.items():
        setattr(obj, k, v)


@pytest.mark.parametrize('goal,status,words', [
    (_goal(stamp=NOW - 0.3), STATUS_STALE, ['0.300 s old', 'max_prediction_age 0.250 s']),
    (_goal(stamp=NOW + 0.3), STATUS_STALE, ['in the future']),
    (_edit(_goal(), lambda g: _set(g.header, frame_id='map')), STATUS_REJECTED_LIMITS,
     ["frame_id 'map'"]),
    (_edit(_goal(), lambda g: _set(g.racket_pose.position, x=math.nan)),
     STATUS_REJECTED_LIMITS, ['racket_pose.position is not finite']),
    (_edit(_goal(), lambda g: _set(g.racket_velocity, z=math.inf)), STATUS_REJECTED_LIMITS,
     ['racket_velocity is not finite']),
    (_edit(_goal(), lambda g: _set(g.racket_pose.orientation, w=2.0)),
     STATUS_REJECTED_LIMITS, ['not a unit quaternion']),
    # the racket centre is 2 cm from the ball centre along -n: each can leave the box alone
    (_goal(hit=(0.4, 0.1, 0.81), beta_deg=-70.0), STATUS_REJECTED_WORKSPACE,
     ['hit point z 0.81 m above the workspace maximum 0.80 m']),
    (_goal(hit=(0.4, 0.1, 0.79), beta_deg=70.0), STATUS_REJECTED_WORKSPACE,
     ['racket centre z 0.81 m above']),
    (_goal(hit=(-0.19, 0.0, 0.3), alpha_deg=0.0, beta_deg=0.0), STATUS_REJECTED_WORKSPACE,
     ['racket centre x -0.21 m below the workspace minimum -0.20 m']),
    (_edit(_goal(), lambda g: _set(g.hit_point, y=0.2)), STATUS_REJECTED_LIMITS,
     ['hit point 0.1000 m from the ball centre the racket pose implies']),
    (_goal(alpha_deg=76.0), STATUS_REJECTED_LIMITS, ['alpha 76.0 deg', 'by 1.0 deg']),
    (_goal(beta_deg=-80.0), STATUS_REJECTED_LIMITS, ['beta -80.0 deg']),
    (_goal(speed=8.01), STATUS_REJECTED_LIMITS, ['racket speed 8.01 m/s over the limit']),
    (_goal(t_hit=NOW + 0.05), STATUS_TOO_LATE, ['too late by 50 ms']),
    (_edit(_goal(), lambda g: _set(g, deadline=to_time(from_time(g.hit_time) - 0.05))),
     STATUS_TOO_LATE, ['later than hit time']),
    (_goal(t_hit=NOW + 2.5), STATUS_REJECTED_LIMITS, ['2.500 s ahead, beyond the horizon']),
])
def test_a_goal_outside_a_limit_is_refused_saying_which(goal, status, words):
    got, reason = gate(goal, WS, NOW)
    assert got == status, reason
    for word in words:
        assert word in reason


def test_a_goal_that_is_not_ok_passes_with_its_own_status():
    goal = goal_to_msg(NOW - 5.0, 'table', 1, 2, 'physics', StrikeGoal.STATUS_CANCELLED,
                       'ball lost')
    assert gate(goal, WS, NOW) == ('cancelled', 'ball lost')


def test_the_gate_reads_its_limits_from_the_workspace():
    tight = Workspace(z_range=(0.2, 0.3), max_racket_speed=1.0, horizon=0.6,
                      max_prediction_age=0.005)
    assert gate(_goal(speed=1.0), tight, NOW - 0.005)[0] == STATUS_OK
    assert gate(_goal(speed=1.5), tight, NOW - 0.005)[0] == STATUS_REJECTED_LIMITS
    assert gate(_goal(speed=1.0), tight, NOW)[0] == STATUS_STALE
    assert gate(_goal(speed=1.0, t_hit=NOW + 0.7), tight, NOW - 0.005)[0] == \
        STATUS_REJECTED_LIMITS


def test_wall_clock_times_keep_their_deadline_to_the_nanosecond():
    """At 1.8e9 s a double holds 0.24 us: the deadline's rounding is no refusal."""
    now = 1797335175.704816896
    for k in range(50):
        t_hit = now + 0.6 + k * 1.37e-7
        assert gate(_goal(t_hit=t_hit, stamp=now), WS, now)[0] == STATUS_OK


def test_a_non_finite_clock_is_an_error():
    with pytest.raises(ValueError, match='now'):
        gate(_goal(), WS, math.nan)


@pytest.mark.parametrize('kwargs,words', [
    (dict(horizon=0.1, lead_time=0.1), ['horizon', 'lead_time']),
    (dict(horizon=0.0), ['horizon']),
    (dict(max_prediction_age=0.0), ['max_prediction_age']),
    (dict(max_prediction_age=math.inf), ['max_prediction_age']),
    (dict(y_range=(-20.0, 0.9)), ['y_range', '10.0 m']),
])
def test_inconsistent_limits_are_refused_naming_the_field(kwargs, words):
    with pytest.raises(ValueError) as err:
        Workspace(**kwargs)
    for word in words:
        assert word in str(err.value)


def test_a_planner_faster_than_the_workspace_is_refused():
    ws = Workspace(max_racket_speed=3.0)
    ws.check_planner_config(PlannerConfig(racket_speed=3.0, max_racket_speed=8.0))
    with pytest.raises(ValueError, match='racket_speed 4.0 m/s exceeds workspace.max_racket'):
        ws.check_planner_config(PlannerConfig(racket_speed=4.0))
    with pytest.raises(ValueError, match='max_racket_speed 8.0 m/s exceeds'):
        ws.check_planner_config(PlannerConfig(speed_mode='free', max_racket_speed=8.0))


def test_every_number_field_has_a_parameter_range():
    import dataclasses
    for f in dataclasses.fields(Workspace):
        if not f.name.endswith('_range'):
            lo, hi = f.metadata['range']
            assert lo <= getattr(WS, f.name) <= hi, f.name
    assert np.isfinite(WS.horizon) and WS.horizon > WS.lead_time
