"""BallState.position_covariance into the predictor: the adapter's check, the FlightBook."""

import numpy as np
import pytest

from pp_msgs.msg import BallState
from pp_predict.adapters import state_covariance_from_msg
from pp_predict.flights import FlightBook


def msg_with(cov):
    msg = BallState(trajectory_id=3)
    msg.position.x, msg.position.y, msg.position.z = 2.0, 0.1, 0.3
    msg.position_covariance = [float(x) for x in np.asarray(cov, dtype=float).reshape(9)]
    return msg


def test_all_zeros_is_unknown_and_a_covariance_comes_back_row_major():
    assert state_covariance_from_msg(BallState()) is None
    cov = np.array([[4e-6, 1e-6, 0.0], [1e-6, 2e-6, 3e-7], [0.0, 3e-7, 1e-6]])
    got = state_covariance_from_msg(msg_with(cov))
    assert got.shape == (3, 3) and np.array_equal(got, cov)
    singular = 1e-6 * np.diag([1.0, 1.0, 0.0])           # positive semi-definite
    assert np.array_equal(state_covariance_from_msg(msg_with(singular)), singular)


@pytest.mark.parametrize('index,value,problem', [
    (4, float('nan'), 'not finite'), (8, float('inf'), 'not finite'),
    (1, 2e-6, 'not symmetric'), (0, -1e-6, 'not positive semi-definite')])
def test_malformed_covariance_is_refused_naming_the_problem(index, value, problem):
    flat = (4e-6 * np.eye(3)).reshape(9)
    flat[index] = value
    with pytest.raises(ValueError, match=f'position_covariance is {problem}'):
        state_covariance_from_msg(msg_with(flat))


def test_flight_book_keeps_covariances_aligned_with_states():
    book = FlightBook()
    covs = [None if k % 3 == 0 else (k + 1) * 1e-6 * np.eye(3) for k in range(12)]
    for k, c in enumerate(covs):
        book.add(5, 0.01 * k, np.array([2.5 - 0.05 * k, 0.0, 0.3]), c)
        book.add(6, 0.01 * k, np.array([2.4 - 0.05 * k, 0.1, 0.3]))  # another, none
    t, p, cov = book.window(5, 0.4, observations=10, max_observations=7,
                            with_covariances=True)
    assert t.shape == (7,) and p.shape == (7, 3) and cov.shape == (7, 3, 3)
    assert np.allclose(t, 0.01 * np.arange(5, 12))
    for j, k in enumerate(range(5, 12)):
        if covs[k] is None:
            assert np.isnan(cov[j]).all()
        else:
            assert np.array_equal(cov[j], covs[k])
    assert np.isnan(book.window(6, 0.4, 10, 80, with_covariances=True)[2]).all()
    # the plain window is unchanged: (t, p)
    t2, p2 = book.window(5, 0.4, observations=10, max_observations=7)
    assert np.array_equal(t2, t) and np.array_equal(p2, p)
    # a refused state adds no covariance either
    with pytest.raises(ValueError, match='not newer'):
        book.add(5, 0.0, np.array([1.0, 0.0, 0.3]), np.eye(3))
    f = book.get(5)
    assert len(f.t) == len(f.p) == len(f.cov) == 12
