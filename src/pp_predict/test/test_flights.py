"""The predictor node's flight bookkeeping (pp_predict.flights), without ROS."""

import numpy as np
import pytest

from pp_physics.geometry import BOUNCE_Z_PASSED
from pp_predict.flights import FlightBook, MAX_FLIGHTS, PAST_STRIKE_MARGIN, TURNED_BACK_MARGIN


def state(x, z=0.3):
    return np.array([x, 0.0, z])


def test_window_waits_for_enough_observations_and_keeps_the_latest():
    book = FlightBook()
    for k in range(12):
        book.add(7, 0.01 * k, state(2.5 - 0.05 * k))
        window = book.window(7, 0.4, observations=10, max_observations=5)
        if k < 9:
            assert window is None
    t, p = window
    assert t.shape == (5,) and p.shape == (5, 3)
    assert np.allclose(t, 0.01 * np.arange(7, 12)) and p[-1, 0] == pytest.approx(2.5 - 0.55)


def test_state_not_newer_is_refused_and_changes_nothing():
    book = FlightBook()
    book.add(1, 1.0, state(2.0))
    for t in (1.0, 0.5):
        with pytest.raises(ValueError, match='flight 1 at .* not newer'):
            book.add(1, t, state(1.9))
    assert len(book.get(1)) == 1
    book.add(2, 0.5, state(2.0))             # another flight has its own clock
    assert len(book.get(2)) == 1


def test_oldest_flight_is_dropped():
    book = FlightBook()
    for traj_id in range(MAX_FLIGHTS + 2):
        book.add(traj_id, 0.0, state(2.0))
    assert len(book) == MAX_FLIGHTS
    assert book.get(0) is None and book.get(1) is None and book.get(2) is not None
    with pytest.raises(ValueError):
        FlightBook(0)


@pytest.mark.parametrize('bounced', [True, False])
def test_flight_is_over_past_the_strike_plane_after_its_bounce(bounced):
    book = FlightBook()
    strike_x = 0.4
    xs = [2.0, 1.2, 0.8, 0.45, strike_x - PAST_STRIKE_MARGIN + 0.001,
          strike_x - PAST_STRIKE_MARGIN - 0.001]
    zs = [0.3, 0.2, BOUNCE_Z_PASSED - 0.01 if bounced else 0.1, 0.2, 0.25, 0.25]
    got = []
    for k, (x, z) in enumerate(zip(xs, zs)):
        book.add(3, 0.05 * k, state(x, z))                  # at most 16 m/s
        got.append(book.window(3, strike_x, observations=3, max_observations=80) is not None)
    # predictions from the third state until the state clearly past the plane
    assert got == [False, False, True, True, True, not bounced]
    assert book.get(3).done is bounced
    if bounced:
        book.add(3, 1.0, state(0.1, 0.3))
        assert book.window(3, strike_x, 3, 80) is None      # stays over
        book.restart()                                      # a new predictor: again
        assert book.get(3).done is False


@pytest.mark.parametrize('bounced', [True, False])
def test_flight_is_over_once_the_ball_turns_back_after_its_bounce(bounced):
    """A struck ball keeps its trajectory id: its return gets no strike predictions."""
    book = FlightBook()
    xs = [2.0 - 0.1 * k for k in range(15)]            # incoming, down to x = 0.6
    xs += [0.6 + 0.02 * k for k in range(1, 6)]        # turned back by up to 0.10 m
    predicted = []
    for k, x in enumerate(xs):
        z = BOUNCE_Z_PASSED / 2 if bounced and k == 8 else 0.3
        book.add(3, 0.01 * k, state(x, z))
        predicted.append(book.window(3, 0.4, observations=3, max_observations=50) is not None)
    turned = [k >= 15 and x > 0.6 + TURNED_BACK_MARGIN for k, x in enumerate(xs)]
    if bounced:
        # predictions while the ball comes in and while noise-sized moves back, then none
        assert predicted == [k >= 2 and not turned[k] and not any(turned[:k])
                             for k in range(len(xs))]
        assert book.get(3).done
    else:
        assert all(predicted[2:]) and not book.get(3).done
