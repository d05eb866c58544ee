"""The input check of every predictor (pp_predict.observations) and the predictors' limits:
duplicate stamps, bad values, stamps out of order, frame rate and gaps, resampling to a
network's rate, networks refusing inputs outside their training range, physics predictors'
spin and rebound bounds."""

import math

import numpy as np
import pytest

from pp_physics.params import BallParams, TableParams
from pp_physics.simulate import simulate
from pp_predict.ann.predictor import ANN_PREDICTORS
from pp_predict.observations import clean_observations, GAP_LIMIT, Refusal, resample
from pp_predict.physics.base import (bound_restitution, bound_spin, MAX_SPIN,
                                     RESTITUTION_RANGE, shrink_spin)
from pp_predict.registry import make_predictor, predictor_names
from pp_predict.spin import poly_fit_ascending

BALL = BallParams()


def flight(w0=(0.0, -60.0, 0.0)):
    return simulate((3.5, 0.1, 0.25), (-6.5, -0.2, 1.5), w0, BALL,
                    TableParams(restitution=0.93), t_max=1.0, dt=0.0005)


def observe(traj, times, noise=0.0, seed=0):
    p = np.array([traj.state_at(float(x), BALL)[0] for x in times])
    if noise:
        p = p + np.random.default_rng(seed).normal(0.0, noise, p.shape)
    return p


def test_clean_input_passes_with_its_rate_and_gaps():
    t = np.arange(10) / 180.0
    t = np.delete(t, 5)                         # one dropped frame: an 11 ms step
    obs = clean_observations(t, np.zeros((9, 3)))
    assert obs.merged == 0 and len(obs.t) == 9
    assert obs.rate_hz == pytest.approx(180.0)
    assert obs.max_gap == pytest.approx(2 / 180.0) and obs.gaps == 0
    t2 = np.append(t, t[-1] + 0.04)             # a 40 ms gap
    obs = clean_observations(t2, np.zeros((10, 3)))
    assert obs.gaps == 1 and obs.max_gap == pytest.approx(0.04) and 0.04 > GAP_LIMIT


def test_duplicate_stamps_are_merged_at_the_mean_position():
    t = np.array([0.0, 0.005, 0.005, 0.005, 0.011])
    p = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 0, 0]], dtype=float)
    obs = clean_observations(t, p)
    assert obs.merged == 2
    np.testing.assert_array_equal(obs.t, [0.0, 0.005, 0.011])
    np.testing.assert_allclose(obs.p[:, 0], [0.0, 2.0, 4.0])


def test_too_few_after_merging_names_the_merge():
    with pytest.raises(ValueError, match='need at least 3, got 2 after merging 1'):
        clean_observations([0.0, 0.01, 0.01], np.zeros((3, 3)), 3)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_values_name_the_index(bad):
    p = np.zeros((6, 3))
    p[4, 1] = bad
    with pytest.raises(ValueError, match='index 4 is not finite'):
        clean_observations(np.arange(6) * 0.005, p)
    t = np.arange(6) * 0.005
    t[2] = bad
    with pytest.raises(ValueError, match='index 2 is not finite'):
        clean_observations(t, np.zeros((6, 3)))


def test_stamps_out_of_order_name_the_index_and_stamps():
    t = np.array([0.0, 0.005, 0.011, 0.008, 0.02])
    with pytest.raises(ValueError, match=r'index 3 has t = 0.008 after t = 0.011 \(index 2\)'):
        clean_observations(t, np.zeros((5, 3)))


@pytest.mark.parametrize('name', predictor_names())
def test_every_predictor_merges_duplicates_and_rejects_disorder(name):
    traj = flight()
    t = 0.002 + np.arange(12) / 169.0
    p = observe(traj, t)
    pred = make_predictor(name)
    ref = pred.predict(t, p, 0.4)
    # the same frame reported twice: merged, the same prediction
    td, pd = np.insert(t, 4, t[4]), np.insert(p, 4, p[4], axis=0)
    pred.reset()
    out = pred.predict(td, pd, 0.4)
    assert (out.strike is None) == (ref.strike is None)
    if ref.strike is not None:
        np.testing.assert_allclose(out.strike.point, ref.strike.point, atol=1e-9)
    bad = t.copy()
    bad[[5, 6]] = bad[[6, 5]]
    pred.reset()
    with pytest.raises(ValueError, match='index 6'):
        pred.predict(bad, p, 0.4)


def test_resample_interpolates_over_a_gap_and_extrapolates_a_little():
    traj = flight()
    t = 0.002 + np.arange(12) / 180.0
    t = np.delete(t, [4, 5])                    # 17 ms gap
    t = t + np.random.default_rng(1).uniform(-4e-4, 4e-4, len(t))   # stamp jitter
    obs = clean_observations(t, observe(traj, t))
    grid = t[0] + np.arange(10) / 169.0
    out = resample(obs, 169.0, 10)
    np.testing.assert_allclose(out, observe(traj, grid), atol=1e-3)


def test_resample_refuses_a_wide_gap_or_a_short_span():
    t = np.concatenate([np.arange(5), 15 + np.arange(5)]) / 180.0     # 61 ms gap
    obs = clean_observations(t, np.zeros((10, 3)))
    with pytest.raises(Refusal, match='gap of 0.0611 s before index 5'):
        resample(obs, 169.0, 10, max_gap=0.05)
    obs = clean_observations(np.arange(10) / 250.0, np.zeros((10, 3)))   # 36 ms of data
    with pytest.raises(Refusal, match='10 at 169.0 Hz'):
        resample(obs, 169.0, 10)


@pytest.mark.parametrize('name', sorted(ANN_PREDICTORS))
def test_networks_give_the_same_strike_at_another_frame_rate(name):
    """Trained at 169 Hz: observations at 180 Hz with jitter and a dropped frame are
    resampled to it, so the prediction barely moves (it read the stamps as 169 Hz before)."""
    traj = flight()
    pred = ANN_PREDICTORS[name]()
    t169 = 0.002 + np.arange(10) / 169.0
    ref = pred.predict(t169, observe(traj, t169))
    assert ref.strike is not None, ref.reason
    t180 = np.delete(0.002 + np.arange(11) / 180.0, 6)
    t180 = t180 + np.random.default_rng(2).uniform(-3e-4, 3e-4, len(t180))
    out = pred.predict(t180, observe(traj, t180))
    assert out.strike is not None, out.reason
    assert np.linalg.norm(out.strike.point - ref.strike.point) < 0.01
    assert out.t_ref == t180[-1] and out.observations_used == 10


@pytest.mark.parametrize('name', sorted(ANN_PREDICTORS))
def test_networks_refuse_inputs_far_outside_their_training_range(name):
    traj = flight()
    t = 0.002 + np.arange(10) / 169.0
    p = observe(traj, t) + np.array([6.0, 2.0, 3.0])      # metres off the launcher
    out = make_predictor(name).predict(t, p)
    assert out.strike is None and out.bounce is None
    assert 'training SDs' in out.reason and 'net 1 input' in out.reason


def test_bound_spin_and_restitution():
    assert np.linalg.norm(bound_spin([3000.0, 0.0, 4000.0])) == pytest.approx(MAX_SPIN)
    np.testing.assert_array_equal(bound_spin([10.0, -20.0, 5.0]), [10.0, -20.0, 5.0])
    np.testing.assert_array_equal(bound_spin([math.nan, 0.0, 0.0]), [0.0, 0.0, 0.0])
    v_in = np.array([-5.0, 0.0, -3.0])
    assert bound_restitution(v_in, [-4.0, 0.0, 6.0])[2] == pytest.approx(
        3.0 * RESTITUTION_RANGE[1])
    assert bound_restitution(v_in, [-4.0, 0.0, 0.3])[2] == pytest.approx(
        3.0 * RESTITUTION_RANGE[0])
    assert bound_restitution(v_in, [-4.0, 0.0, 2.7])[2] == pytest.approx(2.7)


def test_spin_from_a_short_noisy_window_is_shrunk_and_a_long_clean_one_kept():
    traj = flight(w0=(0.0, 0.0, 0.0))           # no spin: any estimate is noise
    t = 0.002 + np.arange(10) / 180.0
    p = observe(traj, t, noise=0.003, seed=4)
    tc = float(t.mean())
    coef = poly_fit_ascending(t, p, 2, tc)
    wild = np.array([0.0, -300.0, 400.0])       # what a noisy fit may claim
    assert np.linalg.norm(shrink_spin(wild, t, p, coef, tc, BALL)) < 100.0
    t = 0.002 + np.arange(30) / 180.0
    p = observe(flight(), t)                    # clean 30 samples: resolved
    coef = poly_fit_ascending(t, p, 2, float(t.mean()))
    w = np.array([0.0, -60.0, 0.0])
    np.testing.assert_allclose(shrink_spin(w, t, p, coef, float(t.mean()), BALL), w,
                               rtol=0.02)
    big = shrink_spin(np.array([0.0, 5000.0, 0.0]), t, p, coef, float(t.mean()), BALL)
    assert np.linalg.norm(big) == pytest.approx(MAX_SPIN)


@pytest.mark.parametrize('name', ['physics/paper002', 'physics/paper003'])
def test_physics_spin_estimates_stay_physical_on_short_noisy_windows(name):
    traj = flight(w0=(0.0, 0.0, 0.0))
    pred = make_predictor(name)
    spins = []
    for seed in range(10):
        t = 0.002 + np.arange(10) / 180.0
        p = observe(traj, t, noise=0.003, seed=seed)
        spins.append(np.linalg.norm(pred.estimate(t, p)[3]))
    assert max(spins) <= MAX_SPIN and np.median(spins) < 150.0
