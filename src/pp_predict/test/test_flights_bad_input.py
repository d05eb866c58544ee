"""Bad ball states into the predictor node's flight book and adapters: each
kind refused and counted, none blocks a flight; a sender that really jumped is followed."""

import numpy as np
import pytest

from pp_common.faults import BadInput
from pp_msgs.msg import BallState
from pp_physics.envelope import Envelope
from pp_predict.adapters import prediction_problem, state_from_msg
from pp_predict.base import FlightEvent, Prediction
from pp_predict.flights import FlightBook

PERIOD = 1.0 / 169.0
FAR_FUTURE = float(2 ** 31 - 1)


def state(k, t0=100.0):
    """(t, p) of the k-th state of an incoming ball at 5 m/s."""
    return t0 + k * PERIOD, np.array([2.5 - 5.0 * k * PERIOD, 0.1, 0.3])


def feed(book, traj_id, ks, t0=100.0):
    for k in ks:
        book.add(traj_id, *state(k, t0))


def test_good_flight_counts_nothing():
    book = FlightBook()
    feed(book, 1, range(40))
    assert len(book.get(1)) == 40 and book.window(1, 0.4, 10, 80) is not None
    assert book.faults.total == 0


@pytest.mark.parametrize('t, kind', [(FAR_FUTURE, 'stamp_jump'), (0.0, 'stamp_jump'),
                                     (100.0, 'out_of_order')])
def test_one_bad_stamp_is_refused_and_the_flight_goes_on(t, kind):
    book = FlightBook()
    feed(book, 1, range(15))
    with pytest.raises(BadInput, match='flight 1') as exc:
        book.add(1, t, state(15)[1])
    assert exc.value.kind == kind and book.faults.counts[kind] == 1
    feed(book, 1, range(15, 30))                 # continues the flight, not the bad state
    assert len(book.get(1)) == 30 and book.faults.counts['flight_restart'] == 0


def test_a_flight_that_starts_with_a_far_future_state_restarts_at_once():
    book = FlightBook()
    book.add(2, FAR_FUTURE, np.array([2.0, 0.0, 0.3]))
    with pytest.raises(BadInput, match='from the last one'):
        book.add(2, *state(0))
    feed(book, 2, range(1, 20))
    assert len(book.get(2)) == 20 and book.get(2).t[0] == state(0)[0]
    assert book.faults.counts['stamp_jump'] == 1 and book.faults.counts['flight_restart'] == 1


def test_a_sender_whose_clock_jumped_is_followed_after_one_state():
    book = FlightBook()
    feed(book, 3, range(12))
    with pytest.raises(BadInput):
        feed(book, 3, [12], t0=5000.0)
    feed(book, 3, range(13, 25), t0=5000.0)
    f = book.get(3)
    assert len(f) == 13 and f.t[0] == state(12, 5000.0)[0] and not f.done


@pytest.mark.parametrize('p, kind', [((1e300, 0.0, 0.3), 'out_of_envelope'),
                                     ((1.0, 0.0, -5.0), 'out_of_envelope'),
                                     ((1.0, 9.0, 0.3), 'out_of_envelope'),
                                     ((np.nan, 0.0, 0.3), 'non_finite')])
def test_impossible_positions_are_refused_and_make_no_flight(p, kind):
    book = FlightBook()
    for k in range(12):
        with pytest.raises(BadInput):
            book.add(4, 100.0 + k * PERIOD, np.array(p))
    assert book.get(4) is None and book.faults.counts[kind] == 12


def test_too_fast_steps_and_velocities_are_refused():
    book = FlightBook()
    feed(book, 5, range(10))
    t, p = state(10)
    with pytest.raises(BadInput, match='speed limit') as exc:
        book.add(5, t, p + [1.0, 0.0, 0.0])          # 1 m in one frame: 174 m/s
    assert exc.value.kind == 'too_fast'
    with pytest.raises(BadInput, match='velocity'):
        book.add(5, t, p, velocity=np.array([0.0, 50.0, 0.0]))
    book.add(5, t, p, velocity=np.array([-5.0, 0.0, 0.0]))
    assert len(book.get(5)) == 11 and book.faults.counts['too_fast'] == 2
    loose = FlightBook(envelope=Envelope(max_speed=200.0))
    feed(loose, 5, range(10))
    loose.add(5, t, p + [1.0, 0.0, 0.0])


def test_a_ball_standing_still_gets_no_prediction():
    book = FlightBook()
    for k in range(12):
        book.add(6, 100.0 + k * PERIOD, np.array([1.0, 0.0, 0.02]))
        assert book.window(6, 0.4, 10, 80) is None
    assert book.faults.counts['standing_still'] == 3
    still = FlightBook(min_speed=0.0)
    for k in range(12):
        still.add(6, 100.0 + k * PERIOD, np.array([1.0, 0.0, 0.02]))
    assert still.window(6, 0.4, 10, 80) is not None


@pytest.mark.parametrize('n', [1, 2])
def test_flights_of_one_or_two_states_get_no_prediction(n):
    book = FlightBook()
    feed(book, 7, range(n))
    assert book.window(7, 0.4, observations=3, max_observations=80) is None
    assert book.faults.total == 0


def msg(**fields):
    m = BallState(trajectory_id=1)
    m.header.stamp.sec = 100
    m.position.x, m.position.y, m.position.z = 1.0, 0.0, 0.3
    for k, v in fields.items():
        obj = m
        *path, last = k.split('__')
        for part in path:
            obj = getattr(obj, part)
        setattr(obj, last, v)
    return m


@pytest.mark.parametrize('fields, problem', [
    (dict(header__stamp__nanosec=1_000_000_000), 'nanosec'),
    (dict(position__z=float('inf')), 'position'),
    (dict(velocity_valid=True, velocity__x=float('nan')), 'velocity'),
    (dict(spin_valid=True, spin__y=float('inf')), 'spin'),
    (dict(reprojection_error_valid=True, reprojection_error=float('nan')),
     'reprojection_error'),
])
def test_adapter_refuses_non_finite_fields(fields, problem):
    with pytest.raises(ValueError, match=problem):
        state_from_msg(msg(**fields))


def test_adapter_reads_a_good_state_and_ignores_invalid_fields():
    traj_id, t, p, v = state_from_msg(msg(velocity__x=float('nan')))     # not valid
    assert (traj_id, t, v) == (1, 100.0, None) and p.tolist() == [1.0, 0.0, 0.3]
    *_, v = state_from_msg(msg(velocity_valid=True, velocity__x=-5.0))
    assert v.tolist() == [-5.0, 0.0, 0.0]
    state_from_msg(msg(reprojection_error=float('nan')))     # not reprojection_error_valid


def test_prediction_problem_finds_a_non_finite_number():
    pred = Prediction(predictor='x', t_ref=0.0, observations_used=10,
                      sample_times=np.array([0.0, 0.01]), points=np.zeros((2, 3)))
    assert prediction_problem(pred) is None
    pred.strike = FlightEvent(t=0.1, point=np.array([0.4, np.inf, 0.2]))
    assert prediction_problem(pred) == 'strike.point is not finite'
    pred.strike = FlightEvent(t=0.1, point=np.array([0.4, 0.1, 0.2]))
    assert prediction_problem(pred) == 'strike.velocity is missing'
    pred.strike.velocity = np.array([-5.0, 0.0, 1.0])
    pred.strike_spin = np.array([0.0, np.nan, 0.0])
    assert prediction_problem(pred) == 'strike_spin is not finite'


def test_random_states_never_raise_more_than_bad_input_and_a_flight_resumes():
    rng = np.random.default_rng(13)
    book = FlightBook()
    extremes = [0.0, -1.0, 1e300, -1e300, np.nan, np.inf, FAR_FUTURE, -5.0]
    for k in range(3000):
        t = rng.choice(extremes) if rng.random() < 0.3 else 100.0 + rng.normal(0, 1.0)
        p = np.where(rng.random(3) < 0.2, rng.choice(extremes, 3), rng.normal(1.0, 1.0, 3))
        traj_id = int(rng.integers(3))
        try:
            book.add(traj_id, float(t), p)
        except BadInput:
            pass
        book.window(traj_id, 0.4, 3, 80)
    for traj_id in range(3):
        refused = 0
        for k in range(12):
            try:
                book.add(traj_id, *state(k, 500.0))
            except BadInput:
                refused += 1                    # the first may not continue the flight
        assert refused <= 1
        t, p = book.window(traj_id, 0.4, 10, 80)
        assert len(t) >= 10 and t[-1] == state(11, 500.0)[0]
