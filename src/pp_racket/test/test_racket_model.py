"""The racket model estimator (pp_racket.racket_model): known coefficients recovered from
synthetic strikes, outliers refused with the reason and never moving the estimate by more
than its standard deviation, the file round trip; the return-flight fit and the strike
observer (pp_racket.strike_observer)."""

import json
import math

import numpy as np
import pytest

from pp_physics.contacts import racket_rebound
from pp_physics.params import BallParams, RACKET_PRESETS, racket_from_spec, RacketParams
from pp_physics.randomize import sample_racket
from pp_physics.simulate import simulate
from pp_racket.base import PlannerConfig, SPEED_FREE
from pp_racket.racket_model import COEFFICIENTS, FILE_FORMAT, RacketModelEstimator
from pp_racket.strike_observer import fit_outgoing, Strike, StrikeObserver

WORN = RACKET_PRESETS['worn']
CONFIG = PlannerConfig(speed_mode=SPEED_FREE)
#: the options of an estimator told that its strikes are exact
EXACT = dict(velocity_out_sd=1e-3, velocity_in_sd=1e-3, spin_sd=0.1,
             hit_scatter=(0.0, 0.0))


def strike(rng, racket=WORN):
    """A random strike of the free-speed kind: incoming ball, face normal, racket moving
    along it, and the outgoing velocity Eq. 2 gives for `racket`."""
    v0 = np.array([rng.uniform(-8, -3), rng.uniform(-1.5, 1.5), rng.uniform(-1, 2.5)])
    w0 = rng.normal(0.0, 60.0, 3)
    n = np.array([1.0, rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.5)])
    n /= np.linalg.norm(n)
    vr = rng.uniform(0.5, 5.0) * n
    v1, _ = racket_rebound(v0, w0, n, vr, racket)
    return v0, w0, n, vr, v1


def feed(est, rng, n, racket=WORN, noise_v=0.0, noise_w=0.0):
    for _ in range(n):
        v0, w0, nrm, vr, v1 = strike(rng, racket)
        est.observe(v0 + rng.normal(0, noise_v, 3) * (noise_v > 0), w0
                    + rng.normal(0, noise_w, 3) * (noise_w > 0), nrm, vr,
                    v1 + rng.normal(0, noise_v, 3) * (noise_v > 0))


def estimate(est):
    return dict(zip(COEFFICIENTS, est.theta))


def test_noise_free_strikes_recover_the_worn_racket_to_one_percent():
    est = RacketModelEstimator(CONFIG, **EXACT)
    feed(est, np.random.default_rng(0), 40)
    got = est.racket()
    assert est.used == 40 and est.summary()['observations_refused'] == 0
    for key in ('k_e', 'k_v', 'k_w', 'k_e_slope'):
        assert abs(getattr(got, key) - getattr(WORN, key)) <= 0.01 * abs(getattr(WORN, key)), key
    # the restitution over the impact speeds of the strikes, to 1 %
    for q in (2.0, 5.0, 9.0):
        assert abs(got.restitution(q) - WORN.restitution(q)) <= 0.01 * WORN.restitution(q)
    # the planners get it through PlannerConfig, the rest of the config kept
    cfg = est.planner_config()
    assert cfg.racket == got and cfg.speed_mode == SPEED_FREE and cfg.ball == CONFIG.ball


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_noisy_strikes_land_within_the_reported_uncertainty(seed):
    """Velocities with 0.05 m/s of noise, the spin with 20 rad/s, each strike's racket
    drawn around the worn one with the simulated world's spread: every coefficient within
    3 standard deviations of the session racket, and the deviations honest (not tiny)."""
    rng = np.random.default_rng(seed)
    est = RacketModelEstimator(CONFIG)
    for _ in range(150):
        racket = sample_racket(rng, WORN)
        v0, w0, n, vr, v1 = strike(rng, racket)
        est.observe(v0 + rng.normal(0, 0.05, 3), w0 + rng.normal(0, 20, 3), n, vr,
                    v1 + rng.normal(0, 0.05, 3))
    sd = est.sd
    assert est.used >= 140
    for i, key in enumerate(COEFFICIENTS):
        err = est.theta[i] - getattr(WORN, key)
        assert abs(err) <= 3.0 * sd[i], (key, est.theta[i], getattr(WORN, key), sd[i])
    assert sd[0] < 0.01 and sd[2] < 0.02 and sd[0] > 1e-4


def test_unknown_spin_is_taken_as_none_with_its_larger_noise():
    rng = np.random.default_rng(4)
    est = RacketModelEstimator(CONFIG)
    for _ in range(100):
        v0, w0, n, vr, v1 = strike(rng, WORN)
        v1, _ = racket_rebound(v0, np.zeros(3), n, vr, WORN)     # a ball without spin
        assert est.observe(v0, None, n, vr, v1), est.last_reason
    assert abs(est.racket().k_e - WORN.k_e) < 0.01 and abs(est.racket().k_v - WORN.k_v) < 0.02


def good_estimator(n=60):
    est = RacketModelEstimator(CONFIG)
    feed(est, np.random.default_rng(5), n, noise_v=0.03)
    return est


def test_outliers_are_refused_with_the_reason():
    est = good_estimator()
    v0, w0, n, vr, v1 = strike(np.random.default_rng(6))
    before = est.theta.copy()
    cases = {
        # the racket missed: the ball flies on as it came
        'no rebound': (v0, w0, n, vr, v0),
        # the ball leaves faster than it came, relative to the face
        'over unit restitution': (v0, w0, n, vr, vr + 1.6 * abs(float((v0 - vr) @ n)) * n),
        # an edge hit: the normal part right, a sideways kick of 2.5 m/s
        'inconsistent': (v0, w0, n, vr, v1 + 2.5 * np.cross(n, [0.0, 0.0, 1.0])),
        # the ball brushes the face
        'glancing': (v0, w0, n, v0 - 0.1 * n + np.cross(n, [0, 0, 1.0]), v1),
        'malformed': (v0, w0, n, vr, [math.nan, 0.0, 0.0]),
    }
    for kind, args in cases.items():
        assert est.observe(*args) is False, kind
        assert est.last_reason.startswith(kind + ':'), (kind, est.last_reason)
        assert est.refused[kind] == 1
    assert np.array_equal(est.theta, before)
    s = est.summary()
    assert s['observations_refused'] == len(cases) and s['observations_used'] == 60
    assert s['refused_by_reason'] == {k: 1 for k in cases}
    with pytest.raises(ValueError, match='unknown estimator options'):
        RacketModelEstimator(CONFIG, forgetting=0.9)
    with pytest.raises(ValueError, match='prior_sd'):
        RacketModelEstimator(CONFIG, prior_sd=(0.1, 0.0, 0.1))


def mahalanobis(delta, cov):
    return float(math.sqrt(delta @ np.linalg.solve(cov, delta)))


@pytest.mark.parametrize('fresh', [True, False])
def test_no_strike_moves_the_estimate_by_more_than_its_standard_deviation(fresh):
    """Any outgoing velocity at all (a net ball's, a wrong ball's, a fit through dropped
    frames: 300 drawn in a 30 m/s cube, 300 the true one off by up to 1.5 m/s), to an
    estimator fresh from its prior or converged: the step, in standard deviations of the
    estimate before it (wear's random walk added), is at most 1."""
    rng = np.random.default_rng(10)
    base = RacketModelEstimator(CONFIG) if fresh else good_estimator(30)
    used = bounded = 0
    for k in range(600):
        est = RacketModelEstimator(CONFIG)
        est.restore(base.to_dict())
        v0, w0, n, vr, v1 = strike(rng)
        v_out = (rng.uniform(-15, 15, 3) if k % 2 else
                 v1 + rng.uniform(-1.5, 1.5) * rng.normal(0.0, 1.0, 3) / math.sqrt(3))
        before = est.theta.copy()
        cov = est.covariance + np.diag(np.square(est.options.process_sd))
        used += est.observe(v0, w0, n, vr, v_out)
        bounded += 'bounded' in est.last_reason
        assert mahalanobis(est.theta - before, cov) <= 1.0 + 1e-9
    # some got through the gates, some of those with their step bounded: the bound itself
    # was tested
    assert used > 30 and bounded > 0, (used, bounded)


def test_a_dropped_frame_return_and_a_net_ball_leave_the_estimate_where_it_was():
    """Through the observer: a return with 3 states in its window is refused before the
    estimator sees it; a 'return' that is a ball dropping off the net (falling back
    toward the robot) is refused as no rebound."""
    est = good_estimator()
    obs = StrikeObserver(est)
    rng = np.random.default_rng(7)
    v0, w0, n, vr, v1 = strike(rng)
    before, cov = est.theta.copy(), est.covariance.copy()
    obs.on_goal(Strike(1, 1, 10.0, n, vr, v0, w0))
    for t in (10.02, 10.05, 10.09):                 # the other frames dropped
        obs.on_state(t, [0.4 + v1[0] * (t - 10.0), 0.0, 0.2])
    (out,) = obs.poll(10.3)
    assert not out.used and '3 return states' in out.reason
    obs.on_goal(Strike(2, 2, 20.0, n, vr, v0, w0))
    for k in range(15):                              # falling back off the net
        t = 20.01 + 0.006 * k
        obs.on_state(t, [0.5 - 1.0 * (t - 20.0), 0.0, 0.25 - 2.0 * (t - 20.0)])
    (out,) = obs.poll(20.3)
    assert not out.used and out.reason.startswith('no rebound'), out.reason
    assert np.array_equal(est.theta, before) and np.array_equal(est.covariance, cov)
    assert obs.pending == 0


def test_the_file_round_trip(tmp_path):
    est = good_estimator()
    est.observe(*strike(np.random.default_rng(8))[:4], [0.0, 0.0, -9.0])  # one refused
    path = est.save(tmp_path / 'sub' / 'racket.json')
    data = json.loads(path.read_text())
    assert data['format'] == FILE_FORMAT and set(data['coefficients']) == set(COEFFICIENTS)
    again = RacketModelEstimator(CONFIG)
    again.load(path)
    assert np.array_equal(again.theta, est.theta)
    assert np.allclose(again.covariance, est.covariance, rtol=0, atol=1e-15)
    assert again.used == est.used and again.refused == est.refused
    assert again.racket() == est.racket() and again.summary()['coefficients'] == \
        est.summary()['coefficients']
    # a missing, a non-JSON and a malformed file: one line naming the file, nothing changed
    fresh = RacketModelEstimator(CONFIG)
    (tmp_path / 'bad.json').write_text('{"format": "pp-racket-model/1", "coefficients": {}}')
    (tmp_path / 'text.json').write_text('k_e = 0.7')
    (tmp_path / 'neg.json').write_text(json.dumps(dict(data, covariance=[[-1, 0, 0],
                                                                         [0, 1, 0],
                                                                         [0, 0, 1]])))
    for name, match in (('none.json', 'cannot read'), ('text.json', 'not JSON'),
                        ('bad.json', 'malformed'), ('neg.json', 'positive definite')):
        with pytest.raises(ValueError, match=match) as info:
            fresh.load(tmp_path / name)
        assert name in str(info.value) and '\n' not in str(info.value)
    assert np.array_equal(fresh.theta, RacketModelEstimator(CONFIG).theta)
    fresh.reset()
    assert fresh.used == 0 and fresh.racket() == CONFIG.racket


def test_racket_specs_and_presets():
    assert racket_from_spec('worn') == WORN and racket_from_spec('nominal') == RacketParams()
    r = racket_from_spec('k_e=0.72, k_v=0.5 k_e_slope=-0.01')
    assert (r.k_e, r.k_v, r.k_e_slope) == (0.72, 0.5, -0.01) and r.k_w == 1500.0 * 0.5 / 0.4
    for bad, match in (('shiny', 'not a preset'), ('k_e=x', 'not a number'),
                       ('k_e=1.5', 'k_e must lie'), ('', 'empty'),
                       ('k_e_slope=0.5', 'k_e_slope must lie')):
        with pytest.raises(ValueError, match=match):
            racket_from_spec(bad)
    # the worn rubber: 10 % less restitution, 30 % more slip, less at harder impacts
    assert WORN.k_e == pytest.approx(0.9 * 0.78) and WORN.k_v == pytest.approx(1.3 * 0.40)
    assert WORN.restitution(7.0) < WORN.restitution(3.0)


def test_the_fit_takes_the_return_back_to_the_hit_time():
    """A return flown by the simulator (drag, Magnus), seen at 169 Hz: the fit of the
    states 8 to 100 ms after the hit gives the outgoing velocity within 2 cm/s exact, and
    within its reported deviation (x 3) through 1 mm of noise."""
    ball = BallParams()
    v1, w1 = np.array([5.5, -0.4, 1.8]), np.array([0.0, 120.0, 10.0])
    ret = simulate(np.array([0.3, 0.1, 0.25]), v1, w1, ball, t_max=0.5, t0=2.0)
    t = 2.0 + np.arange(0.0, 0.3, 1 / 169.0) + 0.003
    t = t[(t >= 2.008) & (t <= 2.1)]
    p = np.array([ret.state_at(x, ball)[0] for x in t])
    exact = fit_outgoing(t, p, 2.0, ball, w1)
    assert np.abs(exact.velocity - v1).max() < 0.02 and exact.states == len(t)
    rng = np.random.default_rng(9)
    noisy = fit_outgoing(t, p + rng.normal(0, 0.001, p.shape), 2.0, ball, w1)
    assert np.abs(noisy.velocity - v1).max() < 3 * noisy.velocity_sd + 0.02
    with pytest.raises(ValueError, match='too few'):
        fit_outgoing(t[:2], p[:2], 2.0)
