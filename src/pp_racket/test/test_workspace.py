"""The robot's workspace: hit box, face-angle and speed limits, lead time."""

import math

import numpy as np
import pytest

from pp_msgs.msg import StrikeGoal
from pp_physics.contacts import racket_normal_from_angles
from pp_racket import workspace
from pp_racket.adapters import STATUS_CODES, STATUS_NAMES
from pp_racket.base import RacketPlan, StrikeRequest
from pp_racket.workspace import (STATUS_NO_SOLUTION, STATUS_OK, STATUS_REJECTED_LIMITS,
                                 STATUS_REJECTED_WORKSPACE, STATUS_TOO_LATE, STATUSES,
                                 Workspace)

WS = Workspace()


def _request(hit_point=(0.4, 0.1, 0.25), t_hit=2.0) -> StrikeRequest:
    return StrikeRequest(hit_point=hit_point, ball_velocity=(-4.0, 0.0, 1.0),
                         target=(2.0, 0.0, 0.0), t_hit=t_hit)


def _plan(alpha_deg=5.0, beta_deg=-10.0, speed=2.0) -> RacketPlan:
    n = racket_normal_from_angles(math.radians(alpha_deg), math.radians(beta_deg))
    return RacketPlan(normal=n, racket_velocity=speed * n)


def test_statuses_map_one_to_one_onto_the_strike_goal_constants():
    for name in STATUSES:
        assert STATUS_CODES[name] == getattr(StrikeGoal, f'STATUS_{name.upper()}')
        assert STATUS_NAMES[STATUS_CODES[name]] == name
    assert len(set(STATUS_CODES.values())) == 6 and workspace.STATUS_CANCELLED == 'cancelled'
    # every constant but STATUS_UNSET is a status a goal is sent with
    assert set(STATUS_NAMES) - set(STATUS_CODES.values()) == {StrikeGoal.STATUS_UNSET}
    assert StrikeGoal().status == StrikeGoal.STATUS_UNSET == 0


def test_a_strike_inside_every_limit_is_ok():
    assert WS.check(_request(), _plan(), now=1.5) == (STATUS_OK, '')


@pytest.mark.parametrize('hit_point,words', [
    ((0.4, 0.1, 0.92), ['z 0.92 m above', 'maximum 0.80 m', 'by 0.12 m']),
    ((0.4, 0.1, -0.05), ['z -0.05 m below', 'minimum 0.00 m']),
    ((1.1, 0.1, 0.3), ['x 1.10 m above', 'maximum 0.80 m']),
    ((-0.5, 0.1, 0.3), ['x -0.50 m below', 'minimum -0.20 m', 'by 0.30 m']),
    ((0.4, 1.2, 0.3), ['y 1.20 m above']),
    ((0.4, -1.0, 0.3), ['y -1.00 m below']),
])
def test_a_hit_point_outside_the_box_is_rejected_saying_where(hit_point, words):
    status, reason = WS.check(_request(hit_point=hit_point), _plan(), now=1.5)
    assert status == STATUS_REJECTED_WORKSPACE
    for word in words:
        assert word in reason


@pytest.mark.parametrize('plan,words', [
    (_plan(alpha_deg=80.0), ['alpha 80.0 deg', '75.0 deg', 'by 5.0 deg']),
    (_plan(alpha_deg=-100.0), ['alpha -100.0 deg']),
    (_plan(beta_deg=-78.0), ['beta -78.0 deg', 'by 3.0 deg']),
    (_plan(speed=9.5), ['racket speed 9.50 m/s', 'limit 8.00 m/s', 'by 1.50 m/s']),
])
def test_a_plan_beyond_the_angle_or_speed_limits_is_rejected_saying_which(plan, words):
    status, reason = WS.check(_request(), plan, now=1.5)
    assert status == STATUS_REJECTED_LIMITS
    for word in words:
        assert word in reason


def test_a_goal_after_the_deadline_is_too_late():
    assert WS.deadline(2.0) == pytest.approx(1.9)
    assert WS.check(_request(t_hit=2.0), _plan(), now=1.9)[0] == STATUS_OK
    status, reason = WS.check(_request(t_hit=2.0), _plan(), now=1.95)
    assert status == STATUS_TOO_LATE
    assert 'too late by 50 ms' in reason and 'lead time 0.100 s' in reason
    assert WS.check(_request(t_hit=2.0), _plan(), now=2.5)[0] == STATUS_TOO_LATE


def test_no_plan_is_no_solution():
    assert WS.check(_request(), None, now=1.5)[0] == STATUS_NO_SOLUTION


def test_the_box_is_checked_before_the_limits_and_the_limits_before_the_clock():
    outside, wild, late = _request(hit_point=(0.4, 0.0, 1.5), t_hit=2.0), _plan(speed=20.0), 3.0
    assert WS.check(outside, wild, late)[0] == STATUS_REJECTED_WORKSPACE
    assert WS.check(_request(t_hit=2.0), wild, late)[0] == STATUS_REJECTED_LIMITS
    assert WS.check(_request(t_hit=2.0), _plan(), late)[0] == STATUS_TOO_LATE


def test_a_custom_workspace():
    ws = Workspace(z_range=(0.1, 0.5), max_beta_deg=30.0, max_racket_speed=3.0, lead_time=0.25)
    assert ws.check(_request(hit_point=(0.4, 0.0, 0.6)), _plan(), 1.0)[0] == \
        STATUS_REJECTED_WORKSPACE
    assert ws.check(_request(), _plan(beta_deg=35.0), 1.0)[0] == STATUS_REJECTED_LIMITS
    assert ws.check(_request(), _plan(speed=3.5), 1.0)[0] == STATUS_REJECTED_LIMITS
    assert ws.check(_request(t_hit=2.0), _plan(), 1.8)[0] == STATUS_TOO_LATE
    assert ws.check(_request(t_hit=2.0), _plan(), 1.7)[0] == STATUS_OK


@pytest.mark.parametrize('kwargs,field', [
    (dict(x_range=(0.8, -0.2)), 'x_range'),
    (dict(y_range=(0.0,)), 'y_range'),
    (dict(z_range=(0.0, float('inf'))), 'z_range'),
    (dict(max_alpha_deg=0.0), 'max_alpha_deg'),
    (dict(max_beta_deg=120.0), 'max_beta_deg'),
    (dict(max_racket_speed=-1.0), 'max_racket_speed'),
    (dict(lead_time=float('nan')), 'lead_time'),
    (dict(lead_time='soon'), 'lead_time'),
])
def test_bad_workspace_fields_are_refused_by_name(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Workspace(**kwargs)


def test_bad_check_inputs_name_the_field():
    with pytest.raises(ValueError, match='now'):
        WS.check(_request(), _plan(), now=float('nan'))
    with pytest.raises(ValueError, match='hit_point'):
        WS.check_hit_point((0.4, 0.0))
    assert np.isfinite(WS.deadline(1.0))
