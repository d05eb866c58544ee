"""The predictor node's core without rclpy: ball state messages in, prediction messages out,
every way a prediction is declined."""

import subprocess
import sys
import warnings

import numpy as np
import pytest

from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallState
from pp_predict.base import FlightEvent, Prediction, Predictor
from pp_predict.core import PREDICTOR_FAULTS, PredictorCore
from pp_predict.registry import make_predictor

PERIOD = 1.0 / 169.0
T0 = 100.0


def position(k):
    """The k-th state of a ball served toward the robot (gravity only)."""
    t = k * PERIOD
    return np.array([2.6 - 5.0 * t, 0.1 + 0.2 * t, 0.3 + 0.5 * t - 4.905 * t * t])


def state(k, traj_id=1, p=None, cov=None, t0=T0):
    msg = BallState(trajectory_id=traj_id)
    msg.header.stamp = to_time(t0 + k * PERIOD)
    msg.header.frame_id = 'table'
    x, y, z = position(k) if p is None else p
    msg.position.x, msg.position.y, msg.position.z = float(x), float(y), float(z)
    if cov is not None:
        msg.position_covariance = [float(c) for c in np.asarray(cov, dtype=float).reshape(9)]
    return msg


class Recorder(Predictor):
    """A stub predictor: records its input, returns `make(t, p)` (a strike by default)."""

    name = 'stub'

    def __init__(self, make=None):
        self.calls = []
        self.make = make

    def predict_with_covariance(self, t, p, covariances, strike_x=0.4):
        self.calls.append((np.array(t), np.array(p), np.array(covariances), strike_x))
        if self.make is not None:
            return self.make(t, p)
        return Prediction('stub', float(t[-1]), len(t), np.array([t[-1] + 0.1]),
                          np.array([[strike_x, 0.0, 0.2]]),
                          strike=FlightEvent(t[-1] + 0.1, np.array([strike_x, 0.0, 0.2]),
                                             np.array([-5.0, 0.0, 1.0])))


def feed(core, ks, **kw):
    return [core.on_state(state(k, **kw)) for k in ks]


def test_a_flight_gets_a_prediction_from_the_observations_th_state_on():
    core = PredictorCore(make_predictor('physics/paper000'), observations=10)
    out = feed(core, range(25))
    assert out[:9] == [None] * 9
    assert all(m is not None for m in out[9:])
    first, last = out[9], out[-1]
    assert first.trajectory_id == 1 and first.predictor == 'physics/paper000'
    assert first.header.frame_id == 'table'
    assert from_time(first.header.stamp) == pytest.approx(T0 + 9 * PERIOD)   # the state's
    assert first.observations_used == 10 and last.observations_used == 25
    assert first.strike_plane_x == pytest.approx(0.4) and last.strike_valid
    assert last.strike_point.x == pytest.approx(0.4)
    assert first.processing_time >= 0.0
    assert core.received == 25 and core.faults.total == 0
    assert core.failures == core.declined == 0 and core.report() is None


def test_the_window_holds_at_most_max_observations_of_the_latest_states():
    stub = Recorder()
    core = PredictorCore(stub, observations=5, max_observations=7, strike_x=0.3)
    out = feed(core, range(12))
    assert len(stub.calls) == 8
    t, p, cov, strike_x = stub.calls[-1]
    assert np.allclose(t, T0 + PERIOD * np.arange(5, 12)) and strike_x == 0.3
    assert p.shape == (7, 3) and np.isnan(cov).all()          # no covariance given
    assert out[-1].strike_plane_x == pytest.approx(0.3)


def test_a_recursive_predictor_gets_the_whole_flight_and_the_stand_still_check_its_window():
    stub = Recorder()
    stub.recursive = True
    core = PredictorCore(stub, observations=5, max_observations=7)
    feed(core, range(12))
    t, p, cov, _ = stub.calls[-1]
    assert np.allclose(t, T0 + PERIOD * np.arange(12)) and p.shape == (12, 3)
    assert cov.shape == (12, 3, 3)
    # the ball comes to rest: its last 7 states stand still, the whole flight would not
    n = len(stub.calls)
    rest = position(11)
    for k in range(12, 20):
        core.on_state(state(k, p=rest))
    assert len(stub.calls) < n + 8 and core.faults.counts.get('standing_still', 0) > 0


def test_the_ekf_filters_each_state_of_a_long_flight_once_as_a_fresh_call_would():
    ekf = make_predictor('physics/ekf')
    core = PredictorCore(ekf, observations=10, max_observations=20)
    added = []
    real_add = ekf._filter.add
    ekf._filter.add = lambda *a: (added.append(a[0]), real_add(*a))[1]
    out = feed(core, range(60))
    assert len(added) == 60 and sorted(set(added)) == added    # each state once, in order
    fresh = make_predictor('physics/ekf').predict(T0 + PERIOD * np.arange(60),
                                                  np.array([position(k) for k in range(60)]))
    assert out[-1].observations_used == 60
    got = np.array(out[-1].positions).reshape(-1, 3)
    assert got.shape == fresh.points.shape and np.allclose(got, fresh.points, atol=1e-9)


def test_a_new_trajectory_id_starts_its_own_window():
    stub = Recorder()
    core = PredictorCore(stub, observations=10)
    feed(core, range(15), traj_id=1)
    assert len(stub.calls) == 6
    out = feed(core, range(15, 25), traj_id=2)                 # the same ball, a new id
    assert out[:9] == [None] * 9 and out[9].trajectory_id == 2
    t, _, _, _ = stub.calls[-1]
    assert np.allclose(t, T0 + PERIOD * np.arange(15, 25))     # none of flight 1's states
    assert core.on_state(state(15, traj_id=1)).trajectory_id == 1   # flight 1 goes on


def test_settings_changed_between_calls_apply_to_the_next_state():
    stub = Recorder()
    core = PredictorCore(stub, observations=10)
    assert feed(core, range(5)) == [None] * 5
    core.observations = 6
    assert core.on_state(state(5)) is not None
    core.strike_x = 0.2
    assert core.on_state(state(6)).strike_plane_x == pytest.approx(0.2)


def test_a_malformed_state_is_counted_and_predicts_nothing():
    stub = Recorder()
    core = PredictorCore(stub, observations=3)
    bad = state(0)
    bad.header.stamp.nanosec = 1_500_000_000
    assert core.on_state(bad) is None
    nan = state(1, p=(float('nan'), 0.0, 0.3))
    assert core.on_state(nan) is None
    assert core.faults.counts['malformed'] == 2 and core.flights.get(1) is None
    core.on_malformed('ball/state', ValueError('truncated'))
    assert core.faults.counts['malformed'] == 3 and core.received == 3
    assert 'no BallState: truncated' in core.faults.due(0.0)[0]
    assert stub.calls == []


def test_a_malformed_covariance_keeps_the_state_with_the_default_noise():
    stub = Recorder()
    core = PredictorCore(stub, observations=3)
    good = 4e-6 * np.eye(3)
    bad = good.copy()
    bad[0, 1] = 1e-6                                            # not symmetric
    core.on_state(state(0, cov=good))
    core.on_state(state(1, cov=bad))
    assert core.on_state(state(2, cov=good)) is not None
    assert core.faults.counts['bad_covariance'] == 1
    _, _, cov, _ = stub.calls[-1]
    assert np.array_equal(cov[0], good) and np.isnan(cov[1]).all()
    assert np.array_equal(cov[2], good)


@pytest.mark.parametrize('p,kind', [((2.5, 0.0, 7.0), 'out_of_envelope'),
                                    ((2.0, 0.0, 0.3), 'too_fast'),
                                    ((float('inf'), 0.0, 0.3), 'malformed')])
def test_a_state_the_flight_book_refuses_predicts_nothing(p, kind):
    core = PredictorCore(Recorder(), observations=3)
    feed(core, range(5))
    assert core.on_state(state(5, p=p)) is None
    assert core.faults.counts[kind] == 1
    assert core.on_state(state(6)) is not None                 # the flight goes on


def test_a_state_out_of_order_is_refused():
    core = PredictorCore(Recorder(), observations=3)
    feed(core, range(5))
    assert core.on_state(state(2)) is None
    assert core.faults.counts['out_of_order'] == 1


def test_a_ball_standing_still_gets_no_prediction():
    stub = Recorder()
    core = PredictorCore(stub, observations=5)
    out = feed(core, range(20), p=(1.5, 0.0, 0.02))
    assert out == [None] * 20 and stub.calls == []
    assert core.faults.counts['standing_still'] == 16


def test_a_flight_past_the_strike_plane_after_its_bounce_is_over():
    stub = Recorder()
    core = PredictorCore(stub, observations=3)
    points = [(1.0, 0.0, 0.3), (0.9, 0.0, 0.1), (0.8, 0.0, 0.03), (0.6, 0.0, 0.1),
              (0.4, 0.0, 0.15), (0.3, 0.0, 0.18), (0.2, 0.0, 0.2)]
    out = [core.on_state(state(20 * k, p=p)) for k, p in enumerate(points)]
    assert [m is not None for m in out] == [False, False, True, True, True, False, False]
    assert core.flights.get(1).done
    core.switch(Recorder())                          # another predictor: predicted again
    assert core.on_state(state(140, p=(0.19, 0.0, 0.2))) is None   # still past the plane


def test_switching_predictors_predicts_the_kept_flights_again():
    first, second = Recorder(), Recorder()
    core = PredictorCore(first, observations=3)
    feed(core, range(5))
    core.flights.get(1).done = True                  # as after its strike
    assert core.on_state(state(5)) is None
    core.switch(second)
    assert core.on_state(state(6)) is not None and len(second.calls) == 1
    assert len(first.calls) == 3


def test_a_prediction_the_predictor_refuses_is_a_failure_reported_with_its_count():
    lines = []

    def refuse(t, p):
        raise ValueError('observations: a gap of 0.1 s')

    core = PredictorCore(Recorder(refuse), observations=3, on_failure=lines.append)
    assert feed(core, range(4)) == [None] * 4
    assert core.failures == 2 and core.faults.total == 0
    assert lines == ['prediction of flight 1 failed: observations: a gap of 0.1 s (1 so far)',
                     'prediction of flight 1 failed: observations: a gap of 0.1 s (2 so far)']
    assert core.report() == ('received 4 states, bad input '
                             f'{dict.fromkeys(PREDICTOR_FAULTS, 0)}, failed predictions 2, '
                             'declined 0')


def test_an_overflow_in_the_predictor_is_numeric_and_not_published():
    def overflow(t, p):
        return 10.0 ** 400

    core = PredictorCore(Recorder(overflow), observations=3)
    assert feed(core, range(3))[-1] is None
    assert core.faults.counts['numeric'] == 1 and core.failures == 0
    assert 'OverflowError' in core.faults.due(0.0)[0]


def test_numpy_warnings_in_a_prediction_are_counted_not_printed():
    stub = Recorder()

    def noisy(t, p):
        np.log(np.zeros(1))                           # RuntimeWarning: divide by zero
        return Recorder.predict_with_covariance(stub, t, p, None)

    core = PredictorCore(Recorder(noisy), observations=3)
    with warnings.catch_warnings():
        warnings.simplefilter('error')                # a printed warning would raise here
        out = feed(core, range(3))[-1]
    assert out is not None and out.strike_valid       # the prediction itself goes out
    assert core.faults.counts['numeric'] == 1


def test_a_prediction_that_is_not_finite_is_not_published():
    def bad(t, p):
        return Prediction('stub', float(t[-1]), len(t), np.array([t[-1] + 0.1]),
                          np.array([[0.4, float('nan'), 0.2]]))

    core = PredictorCore(Recorder(bad), observations=3)
    assert feed(core, range(3))[-1] is None
    assert core.faults.counts['non_finite_prediction'] == 1
    assert 'points is not finite; not published' in core.faults.due(0.0)[0]


@pytest.mark.parametrize('reason,told', [
    ('net 1 input 0 = 9 is 5.0 training SDs', 'stub: net 1 input 0 = 9 is 5.0 training SDs'),
    ('stub: outside its range', 'stub: outside its range')])
def test_a_declined_prediction_is_published_without_strike_and_reported(reason, told):
    lines = []

    def decline(t, p):
        return Prediction('stub', float(t[-1]), len(t), reason=reason)

    core = PredictorCore(Recorder(decline), observations=3, on_decline=lines.append)
    out = feed(core, range(4))
    assert out[2] is not None and not out[2].strike_valid and len(out[2].positions) == 0
    assert core.declined == 2 and core.faults.total == 0
    assert lines[0] == f'no strike for flight 1, published without: {told} (1 so far)'
    assert lines[1].endswith('(2 so far)')
    assert core.report().endswith('failed predictions 0, declined 2')


def test_a_prediction_without_strike_and_without_reason_is_no_decline():
    def miss(t, p):
        return Prediction('stub', float(t[-1]), len(t))

    core = PredictorCore(Recorder(miss), observations=3)
    out = feed(core, range(3))[-1]
    assert out is not None and not out.strike_valid and core.declined == 0


def test_the_processing_time_comes_from_the_timer():
    ticks = iter([1.0, 1.25] * 10)
    core = PredictorCore(Recorder(), observations=3, timer=lambda: next(ticks))
    assert feed(core, range(3))[-1].processing_time == pytest.approx(0.25)


def test_the_core_imports_no_rclpy():
    code = '\n'.join(["import sys; sys.modules['rclpy'] = None",
                      'import pp_predict.core',
                      "assert not [m for m in sys.modules if m.startswith('pp_common.ros_')]"])
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr


def test_a_state_taken_without_prediction_joins_its_flight():
    """A node behind its queue (max_queue_lag) passes predict=False: the state counts in
    the flight's window of the next prediction, nothing is published for it, and the
    report says how many were skipped."""
    core = PredictorCore(make_predictor('physics/paper000'), observations=10)
    feed(core, range(12))
    skipped = [core.on_state(state(k), predict=False) for k in range(12, 18)]
    assert skipped == [None] * 6 and core.skipped == 6
    nxt = core.on_state(state(18))
    assert nxt is not None and nxt.observations_used == 19
    core.faults.add('malformed', 'x')             # the report comes with any fault
    assert 'skipped behind its queue 6' in core.report()
