"""The hit-volume protocol: references by the policy, false hits, failures, 3D coverage."""

import math

import numpy as np
import pytest

from pp_common.trajectory_io import ObservedTrajectory
from pp_physics.hit import choose_hit, HIT, HitBox, HitPolicy, position_at
from pp_predict.base import FlightEvent, Prediction, Predictor
from pp_predict.evaluate import evaluate, SUCCESS_RADIUS
from pp_predict.evaluate_hit import (CHI2_3D_95, evaluate_hit, inside_ellipsoid_95,
                                     reference_hit)
from pp_predict.hit import END_MARGIN

DT = 0.005          #: [s] sample step, 200 Hz
T_BOUNCE = 0.35     #: [s] the bounce, on sample 70
G = 9.81
BOX = HitBox()      #: x [-0.18, 0.78], |y| <= 0.88, z [0.02, 0.78]
RISING, APEX = HitPolicy('rising'), HitPolicy('apex')


def flight(traj_id=0, y0=0.0, vx=-4.0, vy=0.0, vx_after=None, v_up=2.7, t_end=0.85,
           x0=2.6):
    """A ballistic flight from ``x0`` bouncing at T_BOUNCE on the robot's half (x =
    x0 + vx T_BOUNCE), landing at 3 m/s and leaving the table at ``v_up`` [m/s] and
    ``vx_after`` (default ``vx``)."""
    t = np.arange(int(round(t_end / DT)) + 1) * DT
    before = t <= T_BOUNCE
    tau_in, tau = T_BOUNCE - t, t - T_BOUNCE
    x_b = x0 + vx * T_BOUNCE
    x = np.where(before, x0 + vx * t, x_b + (vx if vx_after is None else vx_after) * tau)
    z = np.where(before, 0.02 + 3.0 * tau_in - 0.5 * G * tau_in ** 2,
                 0.02 + v_up * tau - 0.5 * G * tau ** 2)
    return ObservedTrajectory(traj_id, t, np.column_stack([x, y0 + vy * t, z]))


def key(p):
    return round(float(p[0, 1]), 6), round(float(p[0, 0]), 6)


class Truth(Predictor):
    """Predicts each flight as its own recorded samples (found by its first sample), the
    bounce on sample 70; ``shift`` [s] moves the predicted times; ``outcome`` 'none',
    'raise' or 'no_bounce' fails in those ways."""

    name = 'test/truth'

    def __init__(self, flights, shift=0.0, covariance=None, outcome=''):
        self.flights = {key(f.p): f for f in flights}
        self.shift, self.covariance, self.outcome = shift, covariance, outcome
        self.calls = []
        self.end_x_seen = []

    def predict(self, t, p, strike_x=0.4):
        self.calls.append(len(t))
        self.end_x_seen.append(self.end_x)
        if self.outcome == 'none':
            return None
        if self.outcome == 'raise':
            raise ValueError('observations: t must increase strictly')
        f = self.flights[key(p)]
        pred = Prediction(self.name, float(t[-1]), len(t), f.t + self.shift, f.p.copy())
        b = int(round(T_BOUNCE / DT))
        if self.outcome != 'no_bounce':
            pred.bounce = FlightEvent(float(f.t[b]) + self.shift, f.p[b].copy())
        if self.covariance is not None:
            pred.covariance_at = lambda _t: self.covariance
        return pred


def test_the_reference_is_the_policy_on_the_recorded_samples():
    f = flight()
    for policy in (RISING, APEX):
        kind, b, ref = reference_hit(f, BOX, policy)
        status, want = choose_hit(f.t, f.p, None, f.t[70] - 1e-9, BOX, policy)
        assert (kind, b, status) == ('reference', 70, HIT)
        assert ref.t == want.t and np.allclose(ref.point, want.point)
        assert BOX.contains(ref.point)
    # apex: z peaks at tau = 2.7 / g after the bounce
    assert reference_hit(f, BOX, APEX)[2].t == pytest.approx(T_BOUNCE + 2.7 / G, abs=1e-3)


@pytest.mark.parametrize('policy', [RISING, APEX])
def test_a_ball_that_enters_is_scored_near_zero_by_a_perfect_predictor(policy):
    f = flight()
    pred = Truth([f], covariance=np.diag([1e-4, 1e-4, 1e-4]))
    res = evaluate_hit(pred, [f], BOX, policy, observations=10)
    assert res['n'] == 1 and res['skipped'] == 0 and res['failed_predictions'] == 0
    assert res['hits'] == 1 and res['hit_rate'] == 1.0
    assert res['mean_error_mm'] == pytest.approx(0.0, abs=1e-6)
    assert res['success_rate'] == 1.0 and res['share_over_500mm'] == 0.0
    assert res['covariance_coverage_95'] == 1.0 and res['covariance_n'] == 1
    assert res['hit_time_error_ms'] == pytest.approx(0.0, abs=1e-3)
    assert res['bounce_error_mm'] == pytest.approx(0.0)
    ref = reference_hit(f, BOX, policy)[2]
    assert res['mean_lead_s'] == pytest.approx(ref.t - f.t[9])
    assert res['hit_box'] == BOX.as_list() and res['hit_policy'] == policy.name
    assert res['strike_x'] is None
    assert math.isnan(res['false_hit_rate']) and res['n_never_enters'] == 0
    # the predictor sampled its flight through the box, and is put back afterwards
    assert pred.end_x_seen == [BOX.x_range[0] - END_MARGIN] and pred.end_x is None


def test_every_key_of_the_plane_protocol_is_there():
    f = flight()
    plane = evaluate(Truth([f]), [f], 10, 0.4)
    res = evaluate_hit(Truth([f]), [f], BOX, RISING, 10, step_latency=True)
    assert set(plane) <= set(res)
    assert {'hit_rate', 'false_hit_rate', 'hit_box', 'hit_policy', 'mean_lead_s',
            'hit_time_error_ms', 'n_never_enters', 'false_hits'} <= set(res)
    assert 0.0 < res['p50_step_latency_ms'] <= res['p99_step_latency_ms']


def test_the_error_is_3d_at_the_predicted_time():
    f = flight()
    # predicted 20 ms late: the hit point is the truth's at the predicted time + 20 ms
    late = Truth([f], shift=0.02)
    res = evaluate_hit(late, [f], BOX, APEX, observations=10)
    ref = reference_hit(f, BOX, APEX)[2]
    t_hit = ref.t + 0.02
    want = np.linalg.norm(ref.point - position_at(f.t, f.p, t_hit))
    assert res['mean_error_mm'] == pytest.approx(want * 1e3, rel=1e-6)
    assert want > SUCCESS_RADIUS and res['success_rate'] == 0.0
    assert res['hit_time_error_ms'] == pytest.approx(20.0, abs=1e-6)


def never_entering():
    return [flight(1, y0=-0.6, vy=3.5),             # sideways: |y| > 0.9 m before x < 0.8
            flight(2, y0=0.1, vx_after=1.0),        # moving away after its bounce
            flight(3, vx=-2.0, v_up=6.0, x0=1.9)]   # over the box: z > 0.8 m in it


def test_balls_that_never_enter_are_scored_for_false_hits():
    balls = never_entering()
    for f in balls:
        assert reference_hit(f, BOX, RISING)[0] == 'never_enters'
    entering = flight()
    # the truth's own flight says no hit: no false hit
    res = evaluate_hit(Truth(balls + [entering]), balls + [entering], BOX, RISING, 10)
    assert res['n'] == 1 and res['n_never_enters'] == 3
    assert res['false_hits'] == 0 and res['false_hit_rate'] == 0.0
    # a predictor that always predicts the entering flight: every one is a false hit

    class Always(Truth):
        def predict(self, t, p, strike_x=0.4):
            return super().predict(entering.t[:len(t)], entering.p[:len(t)], strike_x)

    res = evaluate_hit(Always([entering]), balls + [entering], BOX, RISING, 10)
    assert res['false_hits'] == 3 and res['false_hit_rate'] == 1.0
    assert res['hit_rate'] == 1.0 and res['n'] == 1
    # a failed prediction on such a ball is no false hit, and no scored error
    res = evaluate_hit(Truth(balls, outcome='raise'), balls, BOX, RISING, 10)
    assert res['never_enters_failed'] == 3 and res['false_hits'] == 0
    assert res['n'] == 0 and res['failed_predictions'] == 0


def test_a_ball_with_no_recorded_bounce_never_enters_and_has_no_lead_time():
    short = flight(4, t_end=0.3)            # the recording ends before the bounce
    assert reference_hit(short, BOX, RISING)[:2] == ('never_enters', None)
    res = evaluate_hit(Truth([short]), [short], BOX, RISING, observations=10)
    assert res['n_never_enters'] == 1 and res['skipped'] == 0
    res = evaluate_hit(Truth([short]), [short], BOX, RISING, lead_time=0.1)
    assert res['n_never_enters'] == 0
    assert res['skipped_detail'] == {'no_reference': 1, 'too_few_observations': 0}


def test_a_recording_that_ends_before_the_policys_point_is_skipped():
    f = flight(t_end=T_BOUNCE + 0.15)     # ends inside the box, rising, before the apex
    assert reference_hit(f, BOX, APEX)[0] == 'skip'
    res = evaluate_hit(Truth([f]), [f], BOX, APEX, observations=10)
    assert res['n'] == 0 and res['skipped_detail'] == {'no_reference': 1,
                                                       'too_few_observations': 0}


def test_a_hit_predicted_outside_the_record_is_its_own_failure():
    f = flight()
    res = evaluate_hit(Truth([f], shift=1.0), [f], BOX, RISING, observations=10)
    assert res['n'] == 1 and res['hits'] == 1 and res['hit_rate'] == 1.0
    assert res['failed_predictions'] == 1 and res['failure_detail']['outside_record'] == 1
    assert res['max_error_mm'] == math.inf and res['success_rate'] == 0.0
    assert res['share_over_500mm'] == 1.0 and math.isnan(res['mean_error_mm'])


@pytest.mark.parametrize('outcome, kind', [('none', 'no_prediction'), ('raise', 'exception'),
                                           ('no_bounce', 'no_hit')])
def test_a_reference_ball_without_a_predicted_hit_fails(outcome, kind):
    f = flight()
    res = evaluate_hit(Truth([f], outcome=outcome), [f], BOX, RISING, observations=10)
    assert res['n'] == 1 and res['failed_predictions'] == 1
    assert res['failure_detail'][kind] == 1 and res['median_error_mm'] == math.inf
    assert res['hit_rate'] == 0.0 and res['hits'] == 0
    if kind == 'exception':
        assert res['failure_messages'] == {
            'ValueError: observations: t must increase strictly': 1}


def test_the_observation_and_lead_time_rules():
    f = flight()
    ref = reference_hit(f, BOX, RISING)[2]
    pred = Truth([f])
    res = evaluate_hit(pred, [f], BOX, RISING, observations=70)    # 70 before the bounce
    assert res['n'] == 1 and pred.calls == [70]
    res = evaluate_hit(pred, [f], BOX, RISING, observations=71)
    assert res['n'] == 0 and res['skipped_detail']['too_few_observations'] == 1
    pred = Truth([f])
    res = evaluate_hit(pred, [f], BOX, RISING, lead_time=0.15)
    want = int(np.count_nonzero(f.t <= ref.t - 0.15 + 1e-9))
    assert pred.calls == [want] and res['mean_observations_used'] == want
    assert res['protocol'] == 'lead_time' and res['lead_time_s'] == 0.15
    assert 0.15 <= res['mean_lead_s'] < 0.15 + DT
    pred = Truth([f])
    pred.min_observations = want + 1
    res = evaluate_hit(pred, [f], BOX, RISING, lead_time=0.15)
    assert res['n'] == 0 and res['skipped_detail']['too_few_observations'] == 1
    # a never-entering ball's lead time is taken before its bounce
    away = flight(2, y0=0.1, vx_after=1.0)
    pred = Truth([away])
    evaluate_hit(pred, [away], BOX, RISING, lead_time=0.1)
    assert pred.calls == [int(np.count_nonzero(away.t <= T_BOUNCE - 0.1 + 1e-9))]


def test_the_95_percent_ellipsoid():
    cov = np.diag([1e-4, 4e-4, 9e-4])          # sd 10, 20, 30 mm
    r = math.sqrt(CHI2_3D_95)
    assert inside_ellipsoid_95(cov, [0.01 * r * 0.999, 0.0, 0.0]) is True
    assert inside_ellipsoid_95(cov, [0.0, 0.0, 0.03 * r * 1.001]) is False
    assert inside_ellipsoid_95(None, [0.0, 0.0, 0.0]) is None
    assert inside_ellipsoid_95(np.zeros((3, 3)), [0.0, 0.0, 0.0]) is None
    assert inside_ellipsoid_95(np.diag([1.0, -1.0, 1.0]), [0.0, 0.0, 0.0]) is False
    assert inside_ellipsoid_95(np.diag([1.0, math.nan, 1.0]), [0.0, 0.0, 0.0]) is False
    with pytest.raises(ValueError, match='covariance'):
        inside_ellipsoid_95(np.eye(2), [0.0, 0.0])
    rng = np.random.default_rng(3)
    c = np.array([[4e-4, 1e-4, 0.0], [1e-4, 9e-4, 2e-4], [0.0, 2e-4, 1e-4]])
    d = rng.multivariate_normal(np.zeros(3), c, size=20000)
    share = np.mean([inside_ellipsoid_95(c, v) for v in d])
    assert share == pytest.approx(0.95, abs=0.005)
