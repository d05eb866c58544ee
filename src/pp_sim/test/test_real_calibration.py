"""The sim-to-real fit (`pp sim calibrate-real`) recovers known physics from synthetic flights.

The synthetic flights are launcher balls like the real development set's (from behind the
far end line toward the robot, 4-6 m/s, backspin, topspin or none, one bounce, sampled at
178 Hz from launch to just past the robot's end line) flown by pp_physics.simulate with a
known C_D per ball, a known table (e, mu) and known anisotropic noise. Tolerances, from the
noise of 2.2 mm along and 1.1 mm across at 178 Hz: C_D within 0.02 per ball, the Magnus term
within 10 %, e within 0.01, mu within 0.03, the noise RMS within 15 %.
"""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from pp_physics.params import BallParams, TableParams
from pp_physics.simulate import simulate
from pp_common.trajectory_io import ObservedTrajectory, read_trajectories, write_trajectories
from pp_sim.real_calibration import FitConfig, fit_contact_model, fit_flights, split_flight
from pp_common.jsonio import write_json
from pp_sim.real_calibration_report import (calibrate, calibrate_file, format_report,
                                            read_groups, rebound_model, summarize)

DATA = (Path(__file__).resolve().parents[3].parent / 'shared' / 'data' / 'real'
        / 'mpi_ball_prediction' / 'mpi_ball_prediction.csv')
NOISE_ALONG, NOISE_ACROSS = 0.0022, 0.0011       #: [m] RMS
FPS = 178.0


def synthetic_flights(n, seed, e, mu, noise=(NOISE_ALONG, NOISE_ACROSS)):
    """`n` one-bounce launcher flights with known C_D, table (e, mu) and noise RMS [m].

    Returns (observed trajectories, truth per traj_id: c_d, k_m w, v_in, v_out).
    """
    rng = np.random.default_rng(seed)
    table = TableParams(restitution=e, friction=mu)
    flights, truth = [], {}
    while len(flights) < n:
        ball = BallParams(drag_coefficient=float(rng.uniform(0.30, 0.55)))
        p0 = [2.72, rng.uniform(-0.05, 0.05), rng.uniform(0.32, 0.40)]
        v0 = [-rng.uniform(4.0, 6.0), rng.uniform(-0.15, 0.15), rng.uniform(1.6, 2.2)]
        w = rng.normal(0.0, 10.0, 3)
        kind = len(flights) % 3                    # none, topspin (-y here), backspin (+y)
        if kind:
            w[1] += (-1.0 if kind == 1 else 1.0) * rng.uniform(80.0, 250.0)
        sim = simulate(p0, v0, w, ball, table, t_max=1.5)
        if not sim.bounces or sim.bounces[0].position[0] < 0.4:
            continue
        bounce = sim.bounces[0]
        t = np.arange(rng.uniform(0.0, 1.0 / FPS), min(bounce.t + 0.35, sim.terminal.t),
                      1.0 / FPS)
        states = [sim.state_at(tk, ball) for tk in t]
        p = np.array([s[0] for s in states])
        u = np.array([s[1] for s in states])
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        a = np.cross(u, [0.0, 0.0, 1.0])
        a /= np.linalg.norm(a, axis=1, keepdims=True)
        b = np.cross(u, a)
        p = p + (rng.normal(0.0, noise[0], (len(t), 1)) * u
                 + rng.normal(0.0, noise[1], (len(t), 1)) * a
                 + rng.normal(0.0, noise[1], (len(t), 1)) * b)
        keep = p[:, 0] > 0.0
        tid = len(flights)
        flights.append(ObservedTrajectory(tid, t[keep], p[keep]))
        truth[tid] = {'c_d': ball.drag_coefficient, 'm': ball.k_m * w,
                      'v_in': bounce.velocity, 'v_out': bounce.velocity_after}
    return flights, truth


@pytest.fixture(scope='module', params=[(0.95, 0.22), (0.88, 0.30)],
                ids=['e0.95-mu0.22', 'e0.88-mu0.30'])
def synthetic(request):
    e, mu = request.param
    flights, truth = synthetic_flights(18, seed=11, e=e, mu=mu)
    groups = {f.traj_id: ('none', 'topspin', 'backspin')[f.traj_id % 3] for f in flights}
    fits, skipped = fit_flights(flights, groups)
    return e, mu, flights, truth, fits, summarize(flights, groups, fits, skipped, FitConfig())


def test_every_synthetic_flight_is_fitted(synthetic):
    _, _, flights, _, _, doc = synthetic
    assert doc['used'] == len(flights), doc['skipped']
    assert set(doc['groups']) == {'none', 'topspin', 'backspin', 'all'}


def test_drag_and_lift_are_recovered_per_flight(synthetic):
    _, _, _, truth, fits, _ = synthetic
    c_d_error = [f.c_d - truth[f.traj_id]['c_d'] for f in fits]
    assert max(abs(d) for d in c_d_error) < 0.02, c_d_error
    assert abs(float(np.median(c_d_error))) < 0.005
    for f in fits:
        m, u = truth[f.traj_id]['m'], f.theta_in[3:6] / np.linalg.norm(f.theta_in[3:6])
        m_perp = float(np.linalg.norm(m - np.dot(m, u) * u))
        if m_perp > 0.15:                          # the spinning balls (80-250 rad/s)
            assert f.magnus_perp == pytest.approx(m_perp, rel=0.10), f.traj_id


def test_contact_velocities_are_recovered(synthetic):
    _, _, _, truth, fits, _ = synthetic
    d_in = np.array([f.v_in - truth[f.traj_id]['v_in'] for f in fits])
    d_out = np.array([f.v_out - truth[f.traj_id]['v_out'] for f in fits])
    assert np.all(np.sqrt(np.mean(d_in ** 2, axis=0)) < 0.02)      # [m/s]
    assert np.all(np.sqrt(np.mean(d_out ** 2, axis=0)) < 0.04)
    # no bias after the bounce beyond the noise of the mean (noise-free flights: < 1 mm/s)
    se = d_out.std(axis=0) / math.sqrt(len(d_out))
    assert np.all(np.abs(d_out.mean(axis=0)) < 3.0 * se + 0.003)


def test_restitution_friction_and_noise_are_recovered(synthetic):
    e, mu, _, _, _, doc = synthetic
    overall = doc['groups']['all']
    fit = overall['contact_fit']
    assert fit['e'] == pytest.approx(e, abs=0.01)
    assert fit['mu'] == pytest.approx(mu, abs=0.03)
    assert fit['sliding_share'] > 0.2              # some bounces slide: mu is identified
    assert fit['mu_range'][0] <= mu <= fit['mu_range'][1] + 0.03
    assert overall['restitution']['median'] == pytest.approx(e, abs=0.01)
    assert overall['residual_along_mm'] == pytest.approx(1e3 * NOISE_ALONG, rel=0.15)
    assert overall['residual_across_mm'] == pytest.approx(1e3 * NOISE_ACROSS, rel=0.15)
    # the fitted contact model explains v_out better than the library's nominal one
    nominal = overall['contact_references'][0]
    assert sum(fit['residual_rms']) < sum(nominal['residual_rms'])
    assert max(fit['residual_rms']) < 0.08                          # [m/s]
    strike = overall['strike']
    assert strike['fitted v_out']['mean_mm'] < 5.0
    assert all(s['failed'] == 0 for s in strike.values())


def test_noise_free_flights_are_recovered_exactly_and_need_the_lift_after_the_bounce():
    """Without noise the fit is exact; and the reason the outgoing fit has m free: with
    m = 0 (the prior SD 1e-9 pins it) the spin a bounce gives the ball bends the flight and
    e comes out low."""
    flights, truth = synthetic_flights(9, seed=5, e=0.92, mu=0.25, noise=(0.0, 0.0))
    ball = BallParams()
    fits = fit_flights(flights, {})[0]
    assert len(fits) == 9
    for f in fits:
        assert f.c_d == pytest.approx(truth[f.traj_id]['c_d'], abs=1e-3)
        assert np.allclose(f.v_out, truth[f.traj_id]['v_out'], atol=2e-3)
        assert f.rms_in < 1e-4 and f.rms_out < 1e-4
    free = fit_contact_model(fits, ball)
    assert free['e'] == pytest.approx(0.92, abs=0.002)
    assert free['mu'] == pytest.approx(0.25, abs=0.01)
    pinned = fit_contact_model(fit_flights(flights, {}, FitConfig(magnus_prior=1e-9))[0], ball)
    assert pinned['e'] < 0.92 - 0.005


def test_flights_without_a_usable_bounce_are_skipped_with_the_reason():
    flights, _ = synthetic_flights(3, seed=2, e=0.92, mu=0.25)
    cfg = FitConfig()
    f0, f1, f2 = flights
    ib = int(np.argmin(f0.p[:, 2]))
    cut = ObservedTrajectory(0, f0.t[:ib + 2], f0.p[:ib + 2])                 # ends at it
    high = ObservedTrajectory(1, f1.t, f1.p + [0.0, 0.0, 0.2])                 # no bounce
    assert split_flight(cut, cfg)[2].startswith('too few samples after the bounce')
    assert split_flight(high, cfg)[2].startswith('no bounce')
    doc = calibrate([cut, high, f2], {0: 'a', 1: 'a', 2: 'b'})
    assert doc['used'] == 1
    assert doc['groups']['a']['skipped'] == {'too few samples after the bounce': 1,
                                             'no bounce': 1}
    assert 'contact_fit' not in doc['groups']['a']
    assert doc['groups']['b']['used'] == 1
    assert 'linear_rebound' not in doc                        # fewer than 8 flights
    with pytest.raises(ValueError, match='fewer than 8'):
        rebound_model(doc)
    assert '| a | 2 | 0 |' in format_report(doc)


def test_file_groups_json_and_rebound_model(tmp_path):
    flights, _ = synthetic_flights(12, seed=3, e=0.92, mu=0.25)
    path = tmp_path / 'real.csv'
    write_trajectories(path, flights)
    with open(tmp_path / 'real_index.csv', 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['traj_id', 'source_file', 'samples'])
        for tr in flights:
            w.writerow([tr.traj_id, f'set_{tr.traj_id % 2}.hdf5', len(tr)])
    assert read_groups(path)[3] == 'set_1'
    doc = calibrate_file(path)
    assert set(doc['groups']) == {'set_0', 'set_1', 'all'}
    assert len(doc['sha256']) == 64
    out = tmp_path / 'cal.json'
    write_json(out, doc)

    def refuse(name):
        raise AssertionError(f'not strict JSON: {name}')
    loaded = json.loads(out.read_text(), parse_constant=refuse)
    assert loaded['groups']['all']['used'] == 12
    model = rebound_model(doc)
    assert model['source'] == doc['sha256'] and model['n'] == 12
    coef = np.array(model['coef'])
    assert coef.shape == (3, 6) and len(model['regressors']) == 6
    assert all(lo <= hi for lo, hi in zip(model['regressor_min'], model['regressor_max']))
    assert all(0.0 < r < 0.5 for r in model['residual_rms'])
    text = format_report(doc)
    assert 'set_0' in text and 'fitted e' in text and 'linear rebound (leave-one-out)' in text


def test_bad_index_and_bad_file_name_the_file(tmp_path):
    path = tmp_path / 'real.csv'
    write_trajectories(path, synthetic_flights(1, seed=4, e=0.92, mu=0.25)[0])
    (tmp_path / 'real_index.csv').write_text('id,file\n0,a.hdf5\n')
    with pytest.raises(ValueError, match='real_index.csv: expected the columns'):
        calibrate_file(path)
    with pytest.raises(ValueError, match='missing.csv: no such file'):
        calibrate_file(tmp_path / 'missing.csv')
    with pytest.raises(ValueError, match='strike_x'):
        FitConfig(strike_x=math.nan)


def test_five_real_flights():
    """Five flights of the real development set, one or two per launcher setting."""
    if not DATA.is_file():
        pytest.skip(f'the real development set is not beside the checkout ({DATA.name})')
    pick = {4: 'backspin', 14: 'backspin', 20: 'no spin', 28: 'topspin', 60: 'no spin'}
    flights = [tr for tr in read_trajectories(DATA) if tr.traj_id in pick]
    doc = calibrate(flights, pick)
    assert doc['used'] == 5, doc['skipped']
    for name, g in doc['groups'].items():
        assert 0.25 < g['c_d']['p5'] <= g['c_d']['p95'] < 0.6, name
        assert g['residual_along_mm'] < 6.0 and g['residual_across_mm'] < 2.5, name
        assert 0.85 < g['restitution']['median'] < 1.02, name
    strike = doc['groups']['all']['strike']['fitted v_out']    # flights that cross x = 0.2 m
    assert strike['n'] >= 3 and strike['failed'] == 0 and strike['mean_mm'] < 5.0
    # the spinning balls fly with more drag than the ones without spin (0.50-0.54: 0.30-0.40)
    assert doc['groups']['backspin']['c_d']['p5'] > doc['groups']['no spin']['c_d']['p95']
