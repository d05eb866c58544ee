"""The evaluation protocols: lead-time selection, failures as infinite errors, coverage."""

import math

import numpy as np
import pytest

from pp_common.trajectory_io import ObservedTrajectory
from pp_predict.base import FlightEvent, Prediction, Predictor
from pp_predict.evaluate import (CHI2_2D_95, check_protocol, covariance_coverage,
                                 duplicate_stamps, error_percentile, evaluate, find_reference,
                                 inside_ellipse_95, select_observations, SUCCESS_RADIUS)

DT = 0.005          #: [s] sample step of the synthetic flight
T_BOUNCE = 0.35     #: [s] its bounce (sample 70, x = 1.2 m, on the robot's half)
VX = -4.0           #: [m/s]
STRIKE_X = 0.21     #: [m] crossed at t = (2.6 - 0.21) / 4 = 0.5975 s, between samples


def flight(traj_id: int = 0, y: float = 0.0) -> ObservedTrajectory:
    """A flight toward the robot with a V-shaped bounce at T_BOUNCE, 200 Hz."""
    t = np.arange(131) * DT
    dt = t - T_BOUNCE
    p = np.column_stack([2.6 + VX * t, np.full_like(t, y),
                         0.02 + 3.0 * np.abs(dt) - 4.905 * dt ** 2])
    return ObservedTrajectory(traj_id, t, p)


def truth(traj: ObservedTrajectory):
    return find_reference(traj, STRIKE_X)


class Recorder(Predictor):
    """Predicts the reference strike plus an offset per trajectory (by y), or fails."""

    name = 'test/recorder'

    def __init__(self, outcomes=None, covariance=None):
        self.calls = []
        self.outcomes = outcomes or {}
        self.covariance = covariance

    def predict(self, t, p, strike_x=0.4):
        self.calls.append((len(t), float(t[-1])))
        y = float(p[0, 1])
        outcome = self.outcomes.get(y, 0.0)
        if outcome == 'none':
            return None
        if outcome == 'raise':
            raise ValueError('observations: t must increase strictly')
        pred = Prediction(self.name, float(t[-1]), len(t))
        if outcome == 'no_strike':
            return pred
        ref = truth(flight(0, y))
        point = ref.strike_point + np.array([0.0, 0.0, outcome])
        pred.strike = FlightEvent(ref.strike_t, point)
        pred.strike_covariance = self.covariance
        return pred


def test_the_synthetic_flight_has_the_reference_it_was_built_with():
    ref = truth(flight())
    assert ref.bounce_index == 70
    assert ref.strike_t == pytest.approx(0.5975)
    assert ref.strike_point[0] == pytest.approx(STRIKE_X)


@pytest.mark.parametrize('lead_time, used', [
    (0.15, 90),      # t <= 0.4475 s: samples 0..89
    (0.2, 80),       # t <= 0.3975 s: samples 0..79
    (0.1475, 91),    # the cut on sample 90 (t = 0.45 s) includes it
    (0.5, 20),       # t <= 0.0975 s: samples 0..19
])
def test_lead_time_uses_every_observation_up_to_s_before_the_strike(lead_time, used):
    traj = flight()
    assert select_observations(traj, truth(traj), lead_time=lead_time) == (used, '')
    rec = Recorder()
    res = evaluate(rec, [traj], strike_x=STRIKE_X, lead_time=lead_time)
    assert rec.calls == [(used, pytest.approx((used - 1) * DT))]
    assert res['n'] == 1 and res['skipped'] == 0 and res['mean_observations_used'] == used
    assert res['protocol'] == 'lead_time' and res['lead_time_s'] == lead_time
    assert res['mean_error_mm'] == pytest.approx(0.0, abs=1e-9)


def test_lead_time_skips_a_flight_with_too_few_observations_then():
    traj = flight()
    # t <= 0.0075 s: two samples, fewer than 3
    assert select_observations(traj, truth(traj), lead_time=0.59) == (0, 'too_few_observations')
    # 20 samples but the predictor needs 25
    assert select_observations(traj, truth(traj), lead_time=0.5, min_observations=25) == (
        0, 'too_few_observations')
    rec = Recorder()
    rec.min_observations = 25
    res = evaluate(rec, [traj], strike_x=STRIKE_X, lead_time=0.5)
    assert rec.calls == [] and res['n'] == 0 and res['skipped'] == 1
    assert res['skipped_detail'] == {'no_reference': 0, 'too_few_observations': 1}


def test_the_observation_protocol_is_unchanged():
    traj = flight()
    rec = Recorder()
    res = evaluate(rec, [traj], 10, STRIKE_X)
    assert rec.calls == [(10, pytest.approx(9 * DT))]
    assert res['protocol'] == 'observations' and res['observations'] == 10
    assert select_observations(traj, truth(traj), observations=71) == (0, 'too_few_observations')
    assert evaluate(Recorder(), [traj], strike_x=STRIKE_X)['observations'] == 10


@pytest.mark.parametrize('kwargs, match', [
    ({'observations': 10, 'lead_time': 0.1}, 'mutually exclusive'),
    ({'observations': 2}, '>= 3'),
    ({'lead_time': 0.0}, '> 0'),
    ({'lead_time': -0.1}, '> 0'),
    ({'lead_time': math.inf}, 'finite'),
])
def test_bad_protocols_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        check_protocol(**kwargs)


def test_failed_predictions_count_as_infinite_errors():
    trajs = [flight(i, y) for i, y in enumerate([0.0, 0.01, 0.02, 0.03, 0.04, 0.05])]
    outcomes = {0.01: 0.03, 0.02: 0.6, 0.03: 'none', 0.04: 'no_strike', 0.05: 'raise'}
    res = evaluate(Recorder(outcomes), trajs, 10, STRIKE_X)
    assert res['n'] == 6 and res['skipped'] == 0
    assert res['failed_predictions'] == 3
    assert res['failure_detail'] == {'no_prediction': 1, 'no_strike': 1, 'exception': 1}
    assert res['failure_messages'] == {'ValueError: observations: t must increase strictly': 1}
    # mean and SD over the three successful ones: 0, 30, 600 mm
    assert res['mean_error_mm'] == pytest.approx(210.0)
    assert res['sd_error_mm'] == pytest.approx(np.std([0.0, 30.0, 600.0]))
    # errors sorted: 0, 30, 600, inf, inf, inf
    assert res['median_error_mm'] == math.inf
    assert res['p95_error_mm'] == math.inf and res['max_error_mm'] == math.inf
    assert res['share_over_500mm'] == pytest.approx(4 / 6)
    assert res['success_rate'] == pytest.approx(2 / 6)
    assert res['p99_latency_ms'] >= res['p50_latency_ms'] >= 0.0
    # one failure in three: the median is finite, the max is not
    res = evaluate(Recorder({0.01: 0.03, 0.02: 'none'}), trajs[:3], 10, STRIKE_X)
    assert res['median_error_mm'] == pytest.approx(30.0)
    assert res['max_error_mm'] == math.inf and res['success_rate'] == pytest.approx(2 / 3)


def test_success_is_the_paddle_radius():
    trajs = [flight(0, 0.0), flight(1, 0.01)]
    res = evaluate(Recorder({0.0: SUCCESS_RADIUS - 1e-6, 0.01: SUCCESS_RADIUS + 1e-6}),
                   trajs, 10, STRIKE_X)
    assert res['success_rate'] == 0.5


def test_error_percentiles_with_infinite_errors():
    assert error_percentile([1.0, 2.0, 3.0], 50) == 2.0
    assert error_percentile([1.0, 2.0, 3.0, 4.0], 50) == pytest.approx(np.median([1, 2, 3, 4]))
    assert error_percentile([1.0, 2.0, math.inf], 50) == 2.0
    assert error_percentile([1.0, 2.0, math.inf, math.inf], 50) == math.inf
    assert error_percentile([math.inf, math.inf], 95) == math.inf
    assert math.isnan(error_percentile([], 50))


def test_the_95_percent_ellipse():
    cov = np.diag([1e-4, 1e-4, 4e-4])       # sd 10 mm in y, 20 mm in z
    assert inside_ellipse_95(cov, [0.02, 0.0]) is True         # 2 sd: d^2 = 4
    assert inside_ellipse_95(cov, [0.0, 0.05]) is False        # 2.5 sd: d^2 = 6.25
    r = math.sqrt(CHI2_2D_95)
    assert inside_ellipse_95(cov, [0.0, 0.02 * r * 0.999]) is True
    assert inside_ellipse_95(cov, [0.0, 0.02 * r * 1.001]) is False
    assert inside_ellipse_95(np.diag([1e-4, 4e-4]), [0.0, 0.03]) is True    # (2, 2) y-z
    assert inside_ellipse_95(None, [0.0, 0.0]) is None
    assert inside_ellipse_95(np.zeros((3, 3)), [0.0, 0.0]) is None          # unknown
    assert inside_ellipse_95(np.diag([1.0, -1e-4, 1e-4]), [0.0, 0.0]) is False
    assert inside_ellipse_95(np.diag([1.0, math.nan, 1e-4]), [0.0, 0.0]) is False
    with pytest.raises(ValueError, match='covariance'):
        inside_ellipse_95(np.eye(4), [0.0, 0.0])
    assert covariance_coverage([True, False, None, True]) == pytest.approx(2 / 3)
    assert covariance_coverage([None, None]) is None


def test_coverage_of_gaussian_residuals_is_95_percent():
    rng = np.random.default_rng(7)
    c = np.array([[4e-4, 3e-4], [3e-4, 9e-4]])      # correlated y-z
    cov = np.zeros((3, 3))
    cov[1:, 1:] = c
    cov[0, 0] = 1.0     # x plays no part
    d = rng.multivariate_normal([0.0, 0.0], c, size=20000)
    cover = covariance_coverage([inside_ellipse_95(cov, r) for r in d])
    assert cover == pytest.approx(0.95, abs=0.005)
    # the same residuals against an ellipse half as wide: P(chi2_2 <= q / 4)
    expected = 1.0 - math.exp(-CHI2_2D_95 / 8.0)
    assert covariance_coverage([inside_ellipse_95(cov / 4, r) for r in d]) == pytest.approx(
        expected, abs=0.01)


def test_evaluate_reports_coverage_only_for_predictors_with_a_covariance():
    trajs = [flight(i, y) for i, y in enumerate([0.0, 0.01, 0.02, 0.03])]
    outcomes = {0.0: 0.0, 0.01: 0.01, 0.02: 0.05, 0.03: 'none'}     # z offsets [m]
    res = evaluate(Recorder(outcomes, np.diag([1e-4, 1e-4, 1e-4])), trajs, 10, STRIKE_X)
    # 0 and 1 sd inside, 5 sd outside; the failed one has no ellipse
    assert res['covariance_coverage_95'] == pytest.approx(2 / 3)
    assert res['covariance_n'] == 3
    res = evaluate(Recorder(outcomes), trajs, 10, STRIKE_X)
    assert res['covariance_coverage_95'] is None and res['covariance_n'] == 0


def test_duplicate_stamps_are_found_and_passed_on():
    traj = flight()
    traj.t[41] = traj.t[40]
    assert duplicate_stamps(traj).tolist() == [41]
    assert duplicate_stamps(flight()).tolist() == []
    rec = Recorder()
    evaluate(rec, [traj], 60, STRIKE_X)
    assert rec.calls == [(60, pytest.approx(59 * DT))]


def test_step_latency_times_the_call_at_one_new_observation():
    traj = flight()
    rec = Recorder()
    res = evaluate(rec, [traj], observations=30, strike_x=STRIKE_X, step_latency=True)
    # the fresh call on 30, then the node-like pair: 29 (untimed), 30 (timed)
    assert [n for n, _ in rec.calls] == [30, 29, 30]
    assert 0.0 < res['p50_step_latency_ms'] <= res['p99_step_latency_ms'] < 1e3
    plain = evaluate(Recorder(), [traj], observations=30, strike_x=STRIKE_X)
    assert math.isnan(plain['p99_step_latency_ms'])
