"""The physics predictors of pp_predict.physics: exactness, spin estimates, serves, bad input."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from pp_physics.geometry import strike_plane_crossing
from pp_physics.params import BallParams, TableParams
from pp_physics.simulate import simulate
from pp_common.trajectory_io import ObservedTrajectory, write_trajectories
from pp_predict import physics
from pp_predict.base import Prediction
from pp_predict.filters import BallEkf, EkfConfig, hermite_root
from pp_predict.spin import (ball_frame, estimate_spin_paper002, magnus_q,
                             paper002_acceleration, poly_fit_ascending)

FPS = 169.0
NAMES = ('physics/paper000', 'physics/paper002', 'physics/paper003', 'physics/ekf',
         'physics/ekf_mm')


def observe(traj, ball, t_end=None, noise=0.0, seed=0, phase=0.002):
    """Positions of a simulated flight at FPS, optionally with isotropic noise [m]."""
    t_end = traj.t[-1] if t_end is None else t_end
    times = np.arange(phase, t_end, 1.0 / FPS)
    p = np.array([traj.state_at(float(x), ball)[0] for x in times])
    if noise > 0.0:
        p = p + np.random.default_rng(seed).normal(0.0, noise, p.shape)
    return times, p


def true_strike(traj, strike_x=0.4):
    """The simulated crossing of the strike plane after the robot-side bounce."""
    b = [e for e in traj.bounces if e.side == 'robot'][0]
    keep = traj.t >= b.t
    return b, strike_plane_crossing(traj.t[keep], traj.p[keep], traj.v[keep], strike_x)


def serve(w0=(0.0, -60.0, 0.0), ball=BallParams(), table=TableParams(restitution=0.93),
          p0=(3.0, 0.15, 0.30), v0=(-6.5, -0.25, 1.4)):
    return simulate(p0, v0, w0, ball, table, t_max=1.2, dt=0.0005)


#: the EKF told the serves' physics (C_D 0.48 as its drag prior, e 0.93, mu 0.2): these
#: tests check each method on its own model; the shipped defaults (the calibrated
#: simulator's middle) are scored by the benchmarks
SERVE_EKF = EkfConfig(ball=BallParams(), table=TableParams(restitution=0.93))


def make(name, **options):
    if name == 'physics/ekf' and not options:
        options = dict(filter=SERVE_EKF)
    return physics.PHYSICS_PREDICTORS[name](**options)


# ---------------------------------------------------------------- exactness


def test_drag_free_parabola_within_1mm():
    ball = BallParams(drag_coefficient=0.0, magnus_coefficient=0.0)
    table = TableParams(restitution=0.92, friction=0.0)
    traj = serve(w0=(0.0, 0.0, 0.0), ball=ball, table=table, v0=(-5.0, -0.2, 1.4))
    t, p = observe(traj, ball)
    pred = physics.make_paper000(ball=ball)
    out = pred.predict(t[:10], p[:10], 0.4)
    bounce, strike = true_strike(traj)
    assert out.bounce is not None and out.strike is not None
    assert np.linalg.norm(out.bounce.point - bounce.position) < 1e-3
    assert abs(out.bounce.t - bounce.t) < 1e-4
    assert np.linalg.norm(out.strike.point - strike.point) < 1e-3
    assert abs(out.strike.t - strike.t) < 1e-4
    assert np.allclose(out.strike.velocity, strike.velocity, atol=1e-3)
    # the samples are on the parabola too
    for ts, ps in zip(out.sample_times[::10], out.points[::10]):
        assert np.linalg.norm(ps - traj.state_at(float(ts), ball)[0]) < 1e-3


def test_ekf_with_zero_drag_and_magnus_is_exact_on_a_parabola():
    ball = BallParams(drag_coefficient=0.0, magnus_coefficient=0.0)
    table = TableParams(restitution=0.92, friction=0.0)
    traj = serve(w0=(0.0, 0.0, 0.0), ball=ball, table=table, v0=(-5.0, -0.2, 1.4))
    t, p = observe(traj, ball)
    pred = physics.make_ekf(filter=EkfConfig(ball=ball, table=table, accel_noise=0.0,
                                             drag_sd=0.0))
    out = pred.predict(t[:10], p[:10])
    _, strike = true_strike(traj)
    assert np.linalg.norm(out.strike.point - strike.point) < 1e-3


def test_hermite_root_of_a_cubic_is_exact():
    # z(t) = 1 - t^3 on [0, 1]: reaches 0.5 at t = 0.5^(1/3)
    tau = hermite_root(1.0, 0.0, 0.0, -3.0, 1.0, 0.5)
    assert tau == pytest.approx(0.5 ** (1.0 / 3.0), abs=1e-9)


def test_paper002_flying_model_is_the_magnus_force_of_the_ball_frame_spin():
    ball = BallParams()
    for v in ([-7.0, 0.5, 1.0], [5.0, -1.0, -2.0], [-3.0, 2.0, 0.5]):
        v = np.array(v)
        frame = ball_frame(v)
        w = 120.0 * frame[:, 0] - 80.0 * frame[:, 2]
        expected = (-ball.k_d * np.linalg.norm(v) * v + ball.k_m * np.cross(w, v)
                    + [0.0, 0.0, -ball.gravity])
        got = paper002_acceleration(*v, (120.0, -80.0, ball.k_d, ball.k_m, ball.gravity))
        assert np.allclose(got, expected, atol=1e-12)


def test_paper002_flying_model_without_spin_is_the_standard_step():
    """Both steps are pp_physics.flight.rk4_stages; with no spin the models are the same."""
    ball = BallParams()
    s = (3.0, 0.1, 0.3, -6.5, -0.2, 1.4, 0.0, 0.0, 0.0)
    a = physics.paper002_step(ball)(s, 0.005)
    b = physics.standard_step(ball)(s, 0.005)
    assert np.allclose(a, b, rtol=0.0, atol=1e-12) and a[6:] == (0.0, 0.0, 0.0)


# ---------------------------------------------------------------- spin estimates


SPINS = [(0.0, -200.0, 0.0), (0.0, 200.0, 0.0), (0.0, 0.0, 250.0), (0.0, -150.0, -150.0)]


def _noise_free_window(w0, n=10):
    ball = BallParams()
    traj = simulate([3.0, 0.1, 0.3], [-7.0, 0.3, 1.0], w0, ball, t_max=0.4)
    t = np.arange(0.0, n / FPS, 1.0 / FPS)[:n]
    p = np.array([traj.state_at(float(x), ball)[0] for x in t])
    return ball, traj, t, p


def _perpendicular(w, v):
    u = v / np.linalg.norm(v)
    return w - np.dot(w, u) * u


@pytest.mark.parametrize('w0', SPINS)
def test_paper002_least_squares_spin_recovers_the_simulated_spin(w0):
    ball, traj, t, p = _noise_free_window(w0)
    tc = float(np.mean(t))
    coef = poly_fit_ascending(t, p, 2, tc)
    w_b = estimate_spin_paper002(t, coef, tc, ball)
    q1, q2 = magnus_q(w_b)
    frame = ball_frame(coef[1])
    v = traj.state_at(tc, ball)[1]
    # Eq 16's Magnus spin q1 X_b + q2 Z_b is the spin across the flight: within 5 % (noise
    # free; the along-flight part of Eqs 22-26 does not enter the flight)
    est, true = q1 * frame[:, 0] + q2 * frame[:, 2], _perpendicular(np.array(w0), v)
    assert np.linalg.norm(est - true) < 0.05 * np.linalg.norm(true)


@pytest.mark.parametrize('w0', SPINS)
def test_paper003_prediction_error_spin_recovers_the_simulated_spin(w0):
    _, traj, t, p = _noise_free_window(w0)
    pred = physics.make_paper003()
    _, _, v, w = pred.estimate(t, p)
    est, true = _perpendicular(w, v), _perpendicular(np.array(w0), v)
    assert np.linalg.norm(est - true) < 0.08 * np.linalg.norm(true)
    assert np.dot(est, true) > 0.0


@pytest.mark.parametrize('w0', SPINS)
def test_ekf_spin_estimate_has_the_sign_and_size_of_the_simulated_spin(w0):
    ball, traj, t, p = _noise_free_window(w0, n=30)
    p = p + np.random.default_rng(3).normal(0.0, 0.0005, p.shape)   # 0.5 mm noise
    ekf = BallEkf(EkfConfig())
    for tk, pk in zip(t, p):
        ekf.add(tk, pk)
    v = traj.state_at(float(t[-1]), ball)[1]
    est, true = _perpendicular(ekf.x[6:9], v), _perpendicular(np.array(w0), v)
    # 30 observations (177 ms): within 10 % of the spin across the flight
    assert np.linalg.norm(est - true) < 0.10 * np.linalg.norm(true)


# ---------------------------------------------------------------- serves


@pytest.fixture(scope='module')
def noisy_serve():
    ball = BallParams()
    traj = serve()
    t, p = observe(traj, ball, noise=0.001, seed=7)
    bounce, strike = true_strike(traj)
    return t, p, bounce, strike


def _check_prediction(out, name, t_ref, bounce, strike, tolerance):
    assert isinstance(out, Prediction) and out.predictor == name
    assert out.t_ref == t_ref
    assert out.bounce is not None and out.strike is not None
    assert np.linalg.norm(out.bounce.point[:2] - bounce.position[:2]) < 2.0 * tolerance + 0.01
    d = out.strike.point - strike.point
    assert math.hypot(d[1], d[2]) < tolerance
    assert out.strike.point[0] == pytest.approx(0.4)
    assert out.strike.velocity[0] < 0.0
    # samples every ~5 ms from the last observation until past the strike plane
    assert out.sample_times[0] == pytest.approx(t_ref)
    assert np.all(np.diff(out.sample_times) <= 0.005 + 1e-9)
    assert out.points.shape == (len(out.sample_times), 3) == out.velocities.shape
    assert out.points[-1, 0] < 0.4 < out.points[0, 0]
    assert out.sample_times[-1] > out.strike.t > out.bounce.t


# noise-free observations of a serve (bounce near x = 0.8, strike at z = 0.2); the
# tolerances are the model error of each method (paper 000: no friction at the bounce,
# paper 002: the fitted linear rebound, paper 003: library-nominal e = 0.90 against 0.93)
SERVE_CASES = [
    ('nospin', 'physics/paper000', 10, 0.035), ('nospin', 'physics/paper000', 30, 0.035),
    ('nospin', 'physics/paper002', 10, 0.020), ('nospin', 'physics/paper002', 30, 0.020),
    ('nospin', 'physics/paper003', 10, 0.012), ('nospin', 'physics/paper003', 30, 0.012),
    ('nospin', 'physics/ekf', 10, 0.012), ('nospin', 'physics/ekf', 30, 0.002),
    ('topspin', 'physics/paper002', 10, 0.025), ('topspin', 'physics/paper002', 30, 0.025),
    ('topspin', 'physics/paper003', 10, 0.015), ('topspin', 'physics/paper003', 30, 0.015),
    ('topspin', 'physics/ekf', 10, 0.010), ('topspin', 'physics/ekf', 30, 0.003),
]


@pytest.fixture(scope='module')
def clean_serves():
    ball = BallParams()
    out = {}
    for kind, w0 in (('nospin', (0.0, 0.0, 0.0)), ('topspin', (0.0, -60.0, 0.0))):
        traj = serve(w0=w0)
        out[kind] = observe(traj, ball) + true_strike(traj)
    return out


@pytest.mark.parametrize('kind,name,observations,tolerance', SERVE_CASES)
def test_each_predictor_predicts_bounce_and_strike_of_a_serve(
        clean_serves, kind, name, observations, tolerance):
    t, p, bounce, strike = clean_serves[kind]
    out = make(name).predict(t[:observations], p[:observations], 0.4)
    _check_prediction(out, name, t[observations - 1], bounce, strike, tolerance)


def test_ekf_predicts_a_noisy_serve_from_30_observations(noisy_serve):
    t, p, bounce, strike = noisy_serve          # 1 mm noise
    out = make('physics/ekf').predict(t[:30], p[:30])
    _check_prediction(out, 'physics/ekf', t[29], bounce, strike, 0.02)


def test_ekf_strike_covariance_is_a_plane_covariance(noisy_serve):
    t, p, _, _ = noisy_serve
    out = make('physics/ekf').predict(t[:10], p[:10])
    cov = out.strike_covariance
    assert cov.shape == (3, 3) and np.allclose(cov, cov.T)
    assert np.all(np.linalg.eigvalsh(cov) > -1e-12)
    assert abs(cov[0, 0]) < 1e-12                       # the point is on the plane
    assert 1e-6 < cov[2, 2] < 1.0                       # a few mm to a few dm in z
    assert physics.make_ekf(covariance=False).predict(t[:10], p[:10]).strike_covariance \
        is None


@pytest.mark.parametrize('name', NAMES)
def test_predictions_after_the_bounce_keep_the_observed_bounce(noisy_serve, name):
    t, p, bounce, strike = noisy_serve
    k = int(np.searchsorted(t, bounce.t)) + 7           # 7 samples after the contact
    assert p[k - 1, 0] > 0.45
    out = make(name).predict(t[:k], p[:k])
    assert out.bounce is not None and out.bounce.t <= t[k - 1]
    assert np.linalg.norm(out.bounce.point[:2] - bounce.position[:2]) < 0.03
    d = out.strike.point - strike.point
    assert math.hypot(d[1], d[2]) < 0.03


def test_bounce_just_behind_the_strike_plane_is_its_own_strike():
    ball = BallParams()
    traj = simulate([3.0, 0.0, 0.3], [-6.5, 0.0, 1.4], [0.0, 0.0, 0.0], ball,
                    TableParams(restitution=0.93), t_max=1.0)
    b = traj.bounces[0]
    strike_x = b.position[0] + 0.01
    t, p = observe(traj, ball, noise=0.0)
    out = physics.make_ekf().predict(t[:30], p[:30], strike_x)
    assert out.strike is not None and out.strike.t == pytest.approx(out.bounce.t)


# ---------------------------------------------------------------- incremental EKF


def test_incremental_ekf_calls_equal_fresh_calls(noisy_serve):
    t, p, bounce, _ = noisy_serve
    inc = physics.make_ekf()
    n_end = int(np.searchsorted(t, bounce.t)) + 12      # through the bounce
    for k in range(3, n_end):
        a = inc.predict(t[:k], p[:k])
        b = physics.make_ekf().predict(t[:k], p[:k])
        assert a.observations_used == b.observations_used == k
        assert np.array_equal(a.sample_times, b.sample_times)
        assert np.array_equal(a.points, b.points)
        for ca, cb in ((a.bounce, b.bounce), (a.strike, b.strike)):
            assert (ca is None) == (cb is None)
            if ca is not None:
                assert ca.t == cb.t and np.array_equal(ca.point, cb.point)
        if a.strike_covariance is not None:
            assert np.array_equal(a.strike_covariance, b.strike_covariance)
    # another flight (or a shorter array) restarts the filter
    c = inc.predict(t[:10], p[:10] + 0.01)
    d = physics.make_ekf().predict(t[:10], p[:10] + 0.01)
    assert np.array_equal(c.points, d.points)


# ---------------------------------------------------------------- bad input


BAD = [
    (np.zeros((5, 1)), np.zeros((5, 3))),                       # t not (K,)
    (np.arange(5) * 0.006, np.zeros((5, 2))),                   # p not (K, 3)
    (np.arange(2) * 0.006, np.zeros((2, 3))),                   # too few
    (np.arange(5) * 0.006, np.full((5, 3), np.nan)),            # not finite
    (np.array([0.0, 0.01, 0.005, 0.02, 0.03]), np.zeros((5, 3))),  # t out of order
]


@pytest.mark.parametrize('name', NAMES)
@pytest.mark.parametrize('t,p', BAD)
def test_bad_observations_raise_value_error(name, t, p):
    with pytest.raises(ValueError, match='observations'):
        make(name).predict(t, p)


@pytest.mark.parametrize('name', NAMES)
def test_bad_strike_x_raises_value_error(noisy_serve, name):
    t, p, _, _ = noisy_serve
    with pytest.raises(ValueError, match='strike_x'):
        make(name).predict(t[:10], p[:10], float('nan'))


def test_bad_configuration_raises_value_error():
    with pytest.raises(ValueError):
        physics.make_ekf(no_such_option=1)
    with pytest.raises(ValueError):
        physics.RolloutConfig(dt=0.0)
    with pytest.raises(ValueError):
        EkfConfig(noise_along=0.0)
    with pytest.raises(ValueError):
        physics.Paper000Config(restitution=1.5)


# ---------------------------------------------------------------- paper 002 rebound model


def _training_flights(n=20, seed=5):
    rng = np.random.default_rng(seed)
    ball, table = BallParams(), TableParams(restitution=0.93)
    out = []
    for i in range(n):
        w = rng.normal(0.0, 120.0, 3)
        traj = simulate([3.0, rng.uniform(-0.3, 0.3), 0.3],
                        [rng.uniform(-7.0, -6.0), rng.uniform(-0.4, 0.4), rng.uniform(1.2, 1.6)],
                        w, ball, table, t_max=1.0)
        if not any(e.side == 'robot' for e in traj.bounces):
            continue
        t, p = observe(traj, ball, noise=0.0005, seed=i)
        keep = p[:, 0] > -0.2
        out.append(ObservedTrajectory(i, t[keep], p[keep]))
    return out


def test_rebound_model_fit_save_load_and_use(tmp_path):
    flights = _training_flights()
    model = physics.fit_rebound_model(flights)
    assert model['n_bounces'] >= 10
    # vertical: v_z' = b3 . (v_z, 1) reproduces e = 0.93 over the training impacts
    vz_in = np.array([v_in[2] for v_in, _, _, _ in physics.rebound_pairs(flights)])
    vz_out = model['b3'][0] * vz_in + model['b3'][1]
    assert np.allclose(vz_out, -0.93 * vz_in, rtol=0.03)
    path = physics.save_rebound_model(model, tmp_path / 'm.json', {'seed': 5, 'n': 14})
    loaded = physics.load_rebound_model(path)
    assert loaded['b1'] == model['b1'] and loaded['source'] == {'seed': 5, 'n': 14}
    pred = physics.make_paper002(model_path=path)
    assert pred.rebound_model is not None
    t, p = flights[0].t, flights[0].p
    assert pred.predict(t[:10], p[:10]).bounce is not None


def test_rebound_model_needs_enough_bounces_and_valid_files(tmp_path):
    with pytest.raises(ValueError, match='trajectories'):
        physics.fit_rebound_model([])
    bad = tmp_path / 'bad.json'
    bad.write_text(json.dumps({'format': physics.REBOUND_MODEL_FORMAT, 'b1': [1.0]}))
    with pytest.raises(ValueError, match='b1'):
        physics.load_rebound_model(bad)
    with pytest.raises(ValueError, match='model_path'):
        physics.make_paper002(model_path=tmp_path / 'missing.json')


def test_paper002_default_model_path_and_physical_fallback(tmp_path, monkeypatch):
    monkeypatch.setenv('PP_CONFIG_DIR', str(tmp_path))
    pred = physics.make_paper002()
    assert pred.rebound_model is None and pred.rebound_source.startswith('physical')
    model = physics.fit_rebound_model(_training_flights())
    physics.save_rebound_model(model, tmp_path / 'models' / physics.REBOUND_MODEL_FILE)
    assert physics.make_paper002().rebound_model['b1'] == model['b1']
    # a relative model path is looked up in the config directory
    assert physics.make_paper002(model_path='models/paper002_rebound.json').rebound_model


def test_fit_rebound_command_line(tmp_path):
    """``python -m pp_predict.physics fit-rebound`` writes a model that make_paper002 uses."""
    train = tmp_path / 'train.csv'
    write_trajectories(train, _training_flights())
    out = tmp_path / 'model.json'
    res = subprocess.run([sys.executable, '-m', 'pp_predict.physics', 'fit-rebound',
                          '--train', str(train), '--out', str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert f'wrote {out}' in res.stdout
    model = physics.load_rebound_model(out)
    assert model['source']['file'] == 'train.csv' and model['n_bounces'] >= 10
    assert physics.make_paper002(model_path=out).rebound_model['b3'] == model['b3']


def test_shipped_rebound_model_records_its_training_set():
    path = physics.default_rebound_model_path()
    assert path.is_file(), f'{path}: the shipped rebound model is missing'
    model = physics.load_rebound_model(path)
    assert model['source']['seed'] >= 1000 and model['source']['n'] == 300


def test_registry_names_and_options():
    assert set(physics.PHYSICS_PREDICTORS) == set(NAMES)
    for name, factory in physics.PHYSICS_PREDICTORS.items():
        assert factory().name == name
    ekf = physics.make_ekf(covariance=False)
    assert ekf.config.covariance is False
