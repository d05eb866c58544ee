"""Prediction -> PredictedTrajectory (pp_msgs contract v2): flat sample arrays, the strike
spin of the EKF, unset fields by their flags (no rclpy.init)."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header

from pp_common.stamps import to_time
from pp_msgs.msg import PredictedTrajectory
from pp_physics.params import BallParams
from pp_physics.simulate import simulate
from pp_predict.adapters import flat, prediction_to_msg, samples
from pp_predict.base import FlightEvent, Prediction
from pp_predict.registry import make_predictor

T0 = 100.0


def _header(t):
    h = Header()
    h.stamp = to_time(t)
    h.frame_id = 'table'
    return h


def _observed_flight(spin=(0.0, -150.0, 0.0), n=25):
    """The first n samples at 200 Hz of a served ball toward the robot (table frame)."""
    traj = simulate(np.array([2.6, 0.1, 0.3]), np.array([-5.5, -0.2, 0.6]),
                    np.array(spin, dtype=float), BallParams(), t_max=1.5, t0=T0)
    t = T0 + 0.005 * np.arange(n)
    return t, np.array([traj.state_at(tk, BallParams())[0] for tk in t])


def test_flat_and_samples_are_inverse_and_refuse_a_length_not_3n():
    rows = np.arange(12.0).reshape(4, 3)
    assert flat(rows).tolist() == list(range(12))
    np.testing.assert_array_equal(samples(flat(rows)), rows)
    with pytest.raises(ValueError, match='velocities must hold 3 N values'):
        samples([1.0, 2.0], 'velocities')


def test_the_sampled_flight_is_flat_and_its_times_are_since_the_stamp():
    pred = Prediction('stub', t_ref=T0, observations_used=10,
                      sample_times=T0 + np.array([0.0, 0.005, 0.01]),
                      points=np.array([[1.0, 0.1, 0.2], [0.97, 0.1, 0.21], [0.94, 0.1, 0.22]]),
                      velocities=np.array([[-6.0, 0.0, 2.0]] * 3))
    msg = prediction_to_msg(pred, _header(T0), 7, 0.4, 0.002)
    assert msg.trajectory_id == 7 and msg.processing_time == 0.002
    assert list(msg.sample_times) == pytest.approx([0.0, 0.005, 0.01])
    assert list(msg.positions[:6]) == [1.0, 0.1, 0.2, 0.97, 0.1, 0.21]
    assert len(msg.velocities) == 9 and msg.velocities[2] == 2.0
    # nothing given, nothing valid, and every unset field zero
    assert not (msg.strike_valid or msg.bounce_valid or msg.strike_spin_valid)
    assert not any(msg.strike_point_covariance) and not any(msg.strike_spin_covariance)
    no_velocities = Prediction('stub', t_ref=T0, observations_used=3)
    assert len(prediction_to_msg(no_velocities, _header(T0), 1, 0.4, 0.0).velocities) == 0
    back = deserialize_message(serialize_message(msg), PredictedTrajectory)
    assert back == msg


def test_a_strike_spin_is_valid_only_with_a_strike():
    pred = Prediction('stub', t_ref=T0, observations_used=10, strike_spin=np.ones(3))
    assert not prediction_to_msg(pred, _header(T0), 1, 0.4, 0.0).strike_spin_valid
    pred.strike = FlightEvent(T0 + 0.3, np.array([0.4, 0.0, 0.2]), np.array([-5.0, 0, 1.0]))
    pred.strike_spin_covariance = np.diag([4.0, 9.0, 16.0])
    msg = prediction_to_msg(pred, _header(T0), 1, 0.4, 0.0)
    assert msg.strike_spin_valid and (msg.strike_spin.x, msg.strike_spin.z) == (1.0, 1.0)
    assert list(msg.strike_spin_covariance) == [4.0, 0, 0, 0, 9.0, 0, 0, 0, 16.0]


def test_the_ekf_gives_the_strike_spin_and_its_covariance_the_others_none():
    t, p = _observed_flight()
    ekf = prediction_to_msg(make_predictor('physics/ekf').predict(t, p, 0.4), _header(t[-1]),
                            1, 0.4, 0.0)
    assert ekf.strike_valid and ekf.strike_spin_valid
    w = np.array([ekf.strike_spin.x, ekf.strike_spin.y, ekf.strike_spin.z])
    assert np.all(np.isfinite(w)) and np.linalg.norm(w) < 1000.0
    cov = np.array(ekf.strike_spin_covariance).reshape(3, 3)
    assert np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) > 0.0)
    assert len(ekf.positions) == 3 * len(ekf.sample_times) == len(ekf.velocities)
    for name in ('physics/paper000', 'physics/paper003'):
        other = prediction_to_msg(make_predictor(name).predict(t, p, 0.4), _header(t[-1]),
                                  1, 0.4, 0.0)
        assert not other.strike_spin_valid and not any(other.strike_spin_covariance), name
