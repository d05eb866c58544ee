"""Message adapters: prediction -> strike request, plan -> StrikeGoal and the standard pair."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import Point, PointStamped, Vector3

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import PredictedTrajectory, StrikeGoal
from pp_physics.flight import acceleration, rk4_step
from pp_physics.params import BallParams
from pp_physics.racket_pose import hit_point_of, racket_normal_from_quaternion
from pp_racket.adapters import (cancel_goal, goal_to_msg, pose_pair, SPIN_SOURCES,
                                spin_from_acceleration, strike_acceleration,
                                strike_acceleration_z, strike_request, target_from_msg)
from pp_racket.base import RacketPlan, StrikeRequest

T0 = 10.0          # stamp of the prediction
T_BOUNCE = 0.10    # after the stamp
T_STRIKE = 0.252
A_Z = -9.0         # after the bounce


def prediction(velocities=True, strike_valid=True, t_strike=T_STRIKE):
    """A flight sampled every 5 ms: falling to a bounce at 0.1 s, then rising with a_z."""
    msg = PredictedTrajectory(trajectory_id=4, predictor='test')
    msg.header.stamp = to_time(T0)
    msg.header.frame_id = 'table'
    times = np.arange(0.0, 0.30, 0.005)
    vz = np.where(times < T_BOUNCE, -1.0 - 9.81 * times, 2.5 + A_Z * (times - T_BOUNCE))
    msg.sample_times = times
    msg.positions = np.column_stack([2.0 - 5.0 * times, 0.0 * times, 0.2 + 0.0 * times]
                                    ).reshape(-1)
    if velocities:
        msg.velocities = np.column_stack([-5.0 + 0.0 * vz, 0.1 + 0.0 * vz, vz]).reshape(-1)
    msg.bounce_valid = True
    msg.bounce_time = to_time(T0 + T_BOUNCE)
    msg.strike_valid = strike_valid
    msg.strike_time = to_time(T0 + t_strike)
    msg.strike_point = Point(x=0.4, y=0.05, z=0.22)
    msg.strike_velocity = Vector3(x=-5.0, y=0.1, z=0.8)
    return msg


def test_strike_request_takes_the_strike_and_estimates_a_z():
    req = strike_request(prediction(), (2.1, 0.0, 0.0))[0]
    assert req.hit_point.tolist() == [0.4, 0.05, 0.22]
    assert req.ball_velocity.tolist() == [-5.0, 0.1, 0.8]
    assert req.target.tolist() == [2.1, 0.0, 0.0]
    assert math.isclose(req.t_hit, T0 + T_STRIKE, abs_tol=1e-9)
    assert math.isclose(req.ball_acceleration_z, A_Z, abs_tol=1e-9)
    assert req.ball_spin is not None                 # what the flight model needs for a_z
    assert strike_request(prediction(), (2.1, 0.0, 0.0),
                          spin_source='none')[0].ball_spin is None
    no_velocities = strike_request(prediction(velocities=False), (2.1, 0.0, 0.0))[0]
    assert no_velocities.ball_spin is None and no_velocities.ball_acceleration_z == -9.81


@pytest.mark.parametrize('spin', [(0.0, -150.0, 0.0), (40.0, 60.0, -200.0), (0.0, 0.0, 0.0)])
def test_spin_from_acceleration_inverts_the_flight_model(spin):
    ball = BallParams()
    v = np.array([-5.0, 0.4, 1.2])
    w = np.array(spin)
    est = spin_from_acceleration(v, acceleration(v, w, ball), ball)
    w_perp = w - np.dot(w, v) / np.dot(v, v) * v     # the part with a Magnus force
    assert np.allclose(est, w_perp, atol=1e-9)
    with pytest.raises(ValueError, match='velocity'):
        spin_from_acceleration(np.zeros(3), np.zeros(3), ball)


def test_request_from_a_sampled_true_flight_recovers_its_spin():
    ball = BallParams()
    w = np.array([10.0, -120.0, 30.0])
    p, v = np.array([0.9, 0.1, 0.05]), np.array([-5.0, 0.2, 1.5])
    msg = PredictedTrajectory(trajectory_id=1, predictor='test')
    msg.header.stamp = to_time(T0)
    times = np.arange(0.0, 0.12, 0.002)
    samples = []
    for _ in times:
        samples.append(v)
        p, v, w = rk4_step(p, v, w, 0.002, ball)
    msg.sample_times = times
    msg.positions = np.zeros(3 * len(times))
    msg.velocities = np.array(samples).reshape(-1)
    msg.strike_valid = True
    msg.strike_time = to_time(T0 + 0.101)
    msg.strike_point = Point(x=0.4, y=0.1, z=0.2)
    msg.strike_velocity = Vector3(x=-5.0, y=0.2, z=0.5)
    req = strike_request(msg, (2.1, 0.0, 0.0), ball)[0]
    k = 50                                         # the pair (0.100, 0.102) around 0.101
    vm = 0.5 * (samples[k] + samples[k + 1])
    w_perp = w - np.dot(w, vm) / np.dot(vm, vm) * vm
    assert np.allclose(req.ball_spin, w_perp, atol=2.0)       # rad/s, of 120
    assert req.ball_acceleration_z == pytest.approx(acceleration(vm, w, ball)[2], abs=0.05)


def spinning(velocities=True):
    """:func:`prediction` with the predictor's own spin at the strike."""
    msg = prediction(velocities)
    msg.strike_spin_valid = True
    msg.strike_spin = Vector3(x=20.0, y=-180.0, z=35.0)
    return msg


def _spin(source, msg):
    req, used = strike_request(msg, (2.1, 0.0, 0.0), spin_source=source)
    return (None if req.ball_spin is None else req.ball_spin.tolist()), used


def test_the_predictions_spin_is_used_when_valid_and_the_estimate_otherwise():
    a, v = strike_acceleration(prediction())
    estimate = spin_from_acceleration(v, a, BallParams())
    assert estimate[1] != pytest.approx(-180.0, abs=50.0)     # the two sources differ
    own = [20.0, -180.0, 35.0]                      # along the velocity too: not estimable
    # auto (the default): the prediction's when valid, else the estimate
    assert _spin('auto', spinning()) == (own, 'prediction')
    w, used = _spin('auto', prediction())
    assert used == 'estimate' and w == pytest.approx(estimate.tolist(), abs=1e-6)
    assert strike_request(spinning(), (2.1, 0.0, 0.0))[0].ball_spin.tolist() == own
    # the flag decides, not the field: a spin given without strike_spin_valid is not read
    unflagged = spinning()
    unflagged.strike_spin_valid = False
    assert _spin('auto', unflagged)[1] == 'estimate'
    # prediction: its spin only; estimate: always the estimate; none: unknown
    assert _spin('prediction', spinning()) == (own, 'prediction')
    assert _spin('prediction', prediction()) == (None, 'none')
    w, used = _spin('estimate', spinning())
    assert used == 'estimate' and w == pytest.approx(estimate.tolist(), abs=1e-6)
    assert _spin('none', spinning()) == (None, 'none')
    # no velocities to estimate from: auto still has the prediction's, else nothing
    assert _spin('auto', spinning(velocities=False)) == (own, 'prediction')
    assert _spin('auto', prediction(velocities=False)) == (None, 'none')
    assert _spin('estimate', spinning(velocities=False)) == (None, 'none')
    # the spin does not change the rest of the request
    a, b = (strike_request(spinning(), (2.1, 0.0, 0.0), spin_source=s)[0]
            for s in ('prediction', 'estimate'))
    assert a.ball_acceleration_z == b.ball_acceleration_z == pytest.approx(A_Z)
    assert a.hit_point.tolist() == b.hit_point.tolist() and a.t_hit == b.t_hit


def test_a_bad_spin_source_or_a_non_finite_valid_spin_is_refused():
    assert SPIN_SOURCES == ('auto', 'prediction', 'estimate', 'none')
    with pytest.raises(ValueError, match="spin_source 'ekf' is not one of"):
        strike_request(spinning(), (2.1, 0.0, 0.0), spin_source='ekf')
    bad = spinning()
    bad.strike_spin.y = float('inf')
    for source in ('auto', 'prediction'):
        with pytest.raises(ValueError, match='strike_spin is not finite'):
            strike_request(bad, (2.1, 0.0, 0.0), spin_source=source)
    assert _spin('estimate', bad)[1] == 'estimate'          # not read: not refused
    assert strike_request(prediction(strike_valid=False), (2.1, 0.0, 0.0)) == (None, 'none')


def test_a_z_falls_back_to_minus_g_without_usable_velocities():
    assert strike_acceleration_z(prediction(velocities=False)) == -9.81
    short = prediction()
    short.velocities = short.velocities[:-3]            # not 3 values per sample time
    assert strike_acceleration_z(short) == -9.81
    assert strike_acceleration_z(prediction(t_strike=0.9)) == -9.81       # no samples near
    # the pair across the bounce is never taken: skipped when the bounce is known,
    # implausible when it is not
    assert strike_acceleration_z(prediction(t_strike=0.0975)) == pytest.approx(A_Z)
    unknown = prediction(t_strike=0.0975)
    unknown.bounce_valid = False
    assert strike_acceleration_z(unknown) in (pytest.approx(-9.81), pytest.approx(A_Z))


def test_no_strike_is_none_and_bad_fields_are_named():
    assert strike_request(prediction(strike_valid=False), (2.1, 0.0, 0.0))[0] is None
    bad = prediction()
    bad.strike_point.y = float('nan')
    with pytest.raises(ValueError, match='strike_point'):
        strike_request(bad, (2.1, 0.0, 0.0))[0]
    bad = prediction()
    bad.strike_velocity = Vector3()
    with pytest.raises(ValueError, match='strike_velocity'):
        strike_request(bad, (2.1, 0.0, 0.0))[0]


REQ = StrikeRequest(hit_point=(0.4, 0.05, 0.22), ball_velocity=(-5.0, 0.1, 0.8),
                    target=(2.1, 0.3, 0.0), t_hit=12.5)
PLAN = RacketPlan(normal=(0.9, 0.1, 0.3), racket_velocity=(1.5, 0.0, 0.0),
                  predicted_landing=(2.09, 0.31, 0.0))


def test_goal_to_msg_puts_the_racket_centre_one_radius_behind_the_ball():
    g = goal_to_msg(12.2, 'table', 4, 17, 'physics', StrikeGoal.STATUS_OK, '', REQ, PLAN,
                    lead_time=0.1, ball_radius=0.02)
    assert (g.trajectory_id, g.goal_id, g.planner) == (4, 17, 'physics')
    assert g.status == StrikeGoal.STATUS_OK and g.strike_valid and g.predicted_landing_valid
    assert g.header.frame_id == 'table' and from_time(g.header.stamp) == pytest.approx(12.2)
    assert from_time(g.hit_time) == pytest.approx(12.5)
    assert from_time(g.deadline) == pytest.approx(12.4)
    o = g.racket_pose.orientation
    q = np.array([o.x, o.y, o.z, o.w])
    n = racket_normal_from_quaternion(q)
    assert np.allclose(n, PLAN.normal, atol=1e-12)
    p = g.racket_pose.position
    centre = np.array([p.x, p.y, p.z])
    assert np.allclose(hit_point_of(centre, n, 0.02), REQ.hit_point, atol=1e-12)
    assert math.isclose(np.linalg.norm(centre - REQ.hit_point), 0.02)
    assert (g.racket_velocity.x, g.racket_angular_velocity.z) == (1.5, 0.0)
    assert (g.target_point.x, g.target_point.y) == (2.1, 0.3)
    assert (g.predicted_landing_point.x, g.ball_velocity.x) == (2.09, -5.0)


def test_goal_without_a_plan_is_never_ok_and_has_no_pose():
    with pytest.raises(ValueError, match='STATUS_OK'):
        goal_to_msg(1.0, 'table', 0, 1, 'physics', StrikeGoal.STATUS_OK, '', REQ, None)
    g = goal_to_msg(12.2, 'table', 4, 18, 'physics', StrikeGoal.STATUS_NO_SOLUTION,
                    'no orientation', REQ, None, lead_time=0.1)
    assert g.reason == 'no orientation' and from_time(g.hit_time) == pytest.approx(12.5)
    assert g.racket_pose.orientation.w == 1.0 and g.racket_pose.position.x == 0.0
    assert g.strike_valid and not g.predicted_landing_valid
    assert g.predicted_landing_point.x == 0.0          # unset: zero, never NaN
    nan_landing = RacketPlan(normal=PLAN.normal, racket_velocity=PLAN.racket_velocity)
    g = goal_to_msg(12.2, 'table', 4, 18, 'physics', StrikeGoal.STATUS_OK, '', REQ,
                    nan_landing)
    assert not g.predicted_landing_valid and g.predicted_landing_point.x == 0.0
    for status in (StrikeGoal.STATUS_UNSET, 7):
        with pytest.raises(ValueError, match='STATUS_'):
            goal_to_msg(1.0, 'table', 0, 1, 'physics', status, '', REQ, None)


def test_cancel_goal_withdraws():
    g = cancel_goal(12.3, 'table', 4, 19, 'physics', 'ball lost', REQ, lead_time=0.1)
    assert g.status == StrikeGoal.STATUS_CANCELLED and g.reason == 'ball lost'
    assert g.goal_id == 19 and from_time(g.deadline) == pytest.approx(12.4)
    assert g.strike_valid
    g = cancel_goal(12.3, 'table', 4, 20, 'physics', 'withdrawn')
    assert g.hit_time.sec == 0 and not g.strike_valid


def test_pose_pair_is_stamped_with_the_hit_time():
    g = goal_to_msg(12.2, 'table', 4, 17, 'physics', StrikeGoal.STATUS_OK, '', REQ, PLAN)
    pose, twist = pose_pair(g)
    for m in (pose, twist):
        assert from_time(m.header.stamp) == pytest.approx(12.5)
        assert m.header.frame_id == 'table'
    assert pose.pose.position == g.racket_pose.position
    assert pose.pose.orientation == g.racket_pose.orientation
    assert (twist.twist.linear.x, twist.twist.linear.y, twist.twist.linear.z) == (1.5, 0, 0)
    assert twist.twist.angular == Vector3()


def test_target_from_msg():
    m = PointStamped()
    m.header.frame_id = 'table'
    m.point = Point(x=2.0, y=0.1, z=0.0)
    assert target_from_msg(m, 'table').tolist() == [2.0, 0.1, 0.0]
    m.header.frame_id = 'map'
    with pytest.raises(ValueError, match='frame_id'):
        target_from_msg(m, 'table')
    m.point.x = float('nan')
    assert target_from_msg(m, 'table') is None          # NaN clears, in any frame


def flight_prediction(hit_policy='rising'):
    """A physical flight after a bounce at x = 1.0 m (t = T0), sampled every 5 ms, its
    strike the crossing of x = 0.4 m (as a plane predictor gives it)."""
    from pp_physics.hit import HitBox
    msg = PredictedTrajectory(trajectory_id=5, predictor='test', hit_policy=hit_policy)
    msg.header.stamp = to_time(T0)
    msg.header.frame_id = 'table'
    t = np.arange(0.0, 0.4, 0.005)
    msg.sample_times = t
    msg.positions = np.column_stack([1.0 - 4.0 * t, 0.1 * t, 0.02 + 3.0 * t - 4.905 * t * t]
                                    ).reshape(-1)
    msg.velocities = np.column_stack([-4.0 + 0 * t, 0.1 + 0 * t, 3.0 - 9.81 * t]).reshape(-1)
    msg.bounce_valid = True
    msg.bounce_time = to_time(T0 - 1e-6)
    msg.strike_valid = True
    msg.strike_time = to_time(T0 + 0.15)
    msg.strike_point = Point(x=0.4, y=0.015, z=0.36)
    msg.strike_velocity = Vector3(x=-4.0, y=0.1, z=1.53)
    msg.strike_plane_x = 0.4
    if hit_policy != 'plane':
        msg.hit_box = HitBox().as_list()
        msg.hit_height = 0.2
    return msg


def test_the_planner_chooses_its_own_hit_on_the_samples():
    from pp_physics.hit import HitBox, HitPolicy
    from pp_racket.adapters import planner_hit
    box = HitBox()
    # the prediction chose by the planner's policy in its box: its own hit
    assert planner_hit(flight_prediction('rising'), box, HitPolicy('rising')) is None
    assert planner_hit(flight_prediction(''), box, HitPolicy('rising')) is None
    assert planner_hit(flight_prediction('plane'), box, None) is None
    # another policy: chosen on the samples, and the request takes it
    msg = flight_prediction('plane')
    hit = planner_hit(msg, box, HitPolicy('rising', height=0.2))
    assert hit.point[2] == pytest.approx(0.2) and hit.t > T0 and hit.point[0] > 0.4
    req = strike_request(msg, (2.1, 0.0, 0.0), hit=hit)[0]
    assert req.hit_point.tolist() == hit.point.tolist() and req.t_hit == hit.t
    assert math.isclose(req.ball_acceleration_z, -9.81, abs_tol=1e-6)
    # the earliest the robot can hit: the prediction's hit (0.15 s) before it is chosen
    # again from then on; one after it stands
    assert planner_hit(flight_prediction('rising'), box, HitPolicy('rising'),
                       T0 + 0.1) is None
    late = planner_hit(flight_prediction('rising'), box, HitPolicy('rising'), T0 + 0.2)
    assert late is not None and late.t >= T0 + 0.2
    # no samples after a bounce: the prediction's own strike, else no strike
    bare = flight_prediction('plane')
    bare.bounce_valid = False
    assert planner_hit(bare, box, HitPolicy('apex')) is None
    bare.strike_valid = False
    assert planner_hit(bare, box, HitPolicy('apex')) is False
    assert strike_request(bare, (2.1, 0.0, 0.0), hit=False) == (None, 'none')
