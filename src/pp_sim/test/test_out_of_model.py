"""The out-of-model truth: its laws differ from pp_physics, and its data sets are what the
configuration says (deterministic, observation effects at their rates)."""

import dataclasses
import json
import math

import numpy as np
import pytest

from pp_physics.contacts import table_rebound
from pp_physics.params import BallParams, TableParams
from pp_physics.simulate import simulate, Trajectory
from pp_sim.dataset import GeneratorConfig, generate
from pp_sim.flight_samples import load_meta, strike_crossing
from pp_sim.launcher import Launcher
from pp_sim.out_of_model import (BallCoefficients, drag_coefficient, FlightLaw,
                                 lift_coefficient, ObservationEffects, observe,
                                 OutOfModelConfig, OutOfModelFlight, ReboundLaw)

CFG = OutOfModelConfig()
#: no table scatter: the bounce is then a function of the state alone
FLAT = dataclasses.replace(CFG, rebound=dataclasses.replace(CFG.rebound, tilt_sd=0.0))


def nominal_flight(cfg=FLAT, seed=0):
    return OutOfModelFlight(cfg, BallCoefficients.draw(cfg, None), np.random.default_rng(seed))


def files(path):
    return [path.read_bytes(), path.with_name('d.truth.npz').read_bytes(),
            path.with_name('d.meta.json').read_bytes()]


def test_the_generator_is_deterministic_and_says_its_truth(tmp_path):
    a, b = tmp_path / 'a' / 'd.csv', tmp_path / 'b' / 'd.csv'
    for out in (a, b):
        generate(GeneratorConfig(n=4, seed=2101, truth='out-of-model'), out)
    assert files(a) == files(b)
    meta = load_meta(a)
    assert meta['truth'] == 'out-of-model' and meta['n'] == 4
    assert meta['out_of_model']['observation']['fps'] == 178.0
    for t in meta['trajectories']:
        # kept only when bouncing once, on the robot's half, before anything else
        assert [b['side'] for b in t['bounces']] == ['robot']
        assert t['end']['kind'] != 'net'
        assert set(t['coefficients']) == {'drag_scale', 'lift_scale', 'e0', 'friction'}
    # the in-model default has no truth key (its files are as before the option)
    generate(GeneratorConfig(n=1, seed=2101), tmp_path / 'c' / 'd.csv')
    assert 'truth' not in load_meta(tmp_path / 'c' / 'd.csv')
    with pytest.raises(ValueError, match='truth'):
        GeneratorConfig(truth='other')


def test_the_same_launch_crosses_the_strike_plane_elsewhere_than_pp_physics():
    launcher = Launcher(seed=11)
    diffs = []
    for _ in range(12):
        serve = launcher.serve()
        ours = nominal_flight().fly(serve.p0, serve.v0, serve.w0)
        theirs = simulate(serve.p0, serve.v0, serve.w0, BallParams(), TableParams(), t_max=3.0)
        a, b = strike_crossing(ours, 0.2), strike_crossing(theirs, 0.2)
        if a and b:
            diffs.append(np.linalg.norm(np.subtract(a['point'], b['point'])))
    assert len(diffs) >= 4
    assert np.median(diffs) > 0.01          # centimetres apart: a different model


def test_spin_decays_with_the_distance_flown():
    flight = nominal_flight()
    w0 = np.array([0.0, -300.0, 50.0])
    traj = flight.fly([2.5, 0.0, 1.5], [-6.0, 0.0, 3.0], w0)
    before = traj.t < traj.events[0].t
    t, v, w = traj.t[before], traj.v[before], traj.w[before]
    path = np.concatenate([[0.0], np.cumsum(0.5 * (np.linalg.norm(v[1:], axis=1)
                                                   + np.linalg.norm(v[:-1], axis=1))
                                            * np.diff(t))])
    expected = np.linalg.norm(w0) * np.exp(-CFG.flight.spin_decay * path)
    assert np.allclose(np.linalg.norm(w, axis=1), expected, rtol=1e-5)
    assert np.allclose(np.cross(w[-1], w0), 0.0, atol=1e-6)     # the axis stays
    assert np.linalg.norm(w[-1]) < 0.9 * np.linalg.norm(w0)


def test_drag_rises_and_lift_saturates_with_the_spin_ratio():
    law, r, v = FlightLaw(), 0.02, 10.0
    spins = [s * v / r for s in (0.0, 0.1, 0.3, 0.6, 1.0, 2.0)]
    cd = [drag_coefficient(v, w, law, r) for w in spins]
    cl = [lift_coefficient(v, w, law, r) for w in spins]
    assert 0.38 < cd[0] < 0.42 and 0.52 < cd[-1] < 0.56 and np.all(np.diff(cd) > 0)
    ratio = [c / (w * r / v) for c, w in zip(cl[1:], spins[1:])]
    assert np.all(np.diff(ratio) < 0)       # not proportional to |w|: saturating
    assert cl[-1] < 1.0 / law.lift_b
    # the Reynolds number matters: a slow ball has another C_D at the same S
    assert drag_coefficient(4.0, 0.0, law, r) != drag_coefficient(20.0, 0.0, law, r)


@pytest.mark.parametrize('vz', [1.0, 2.0, 3.0, 4.5])
def test_restitution_falls_with_impact_speed(vz):
    flight = nominal_flight()
    v1, _ = flight.rebound(np.array([-5.0, 0.0, -vz]), np.zeros(3))
    e = v1[2] / vz
    law = ReboundLaw()
    assert e == pytest.approx(min(law.e0 - law.e1 * vz, law.e_range[1]), abs=1e-12)
    # pp_physics' bounce has one e whatever the speed
    v2, _ = table_rebound(np.array([-5.0, 0.0, -vz]), np.zeros(3), BallParams(), TableParams())
    assert v2[2] / vz == pytest.approx(TableParams().restitution)


def test_a_gripping_bounce_reverses_the_contact_slip():
    flight, r = nominal_flight(), 0.02
    v, w = np.array([-3.0, 0.2, -3.0]), np.array([0.0, -140.0, 0.0])   # small slip
    n = np.array([0.0, 0.0, 1.0])
    slip = v - (v @ n) * n + r * np.cross(w, -n)
    v1, w1 = flight.rebound(v, w)
    slip1 = v1 - (v1 @ n) * n + r * np.cross(w1, -n)
    assert np.allclose(slip1, -CFG.rebound.tangential_restitution * slip, atol=1e-12)
    # pp_physics' rolling case ends the slip instead
    v2, w2 = table_rebound(v, w, BallParams(), TableParams())
    assert np.allclose(v2 - (v2 @ n) * n + r * np.cross(w2, -n), 0.0, atol=1e-12)


def test_the_table_scatter_tilts_each_bounce():
    flight = nominal_flight(CFG, seed=3)
    outs = np.array([flight.rebound(np.array([-6.0, 0.0, -3.0]), np.zeros(3))[0]
                     for _ in range(400)])
    assert np.std(outs[:, 1]) > 0.02        # sideways kicks a flat table never gives


def straight_flight(seconds=200.0):
    """A slow straight flight inside the observed x window, long enough for rates."""
    t = np.linspace(0.0, seconds, 2001)
    p = np.stack([3.0 - 0.01 * t, np.zeros_like(t), 0.3 + 0.0 * t], axis=1)
    v = np.tile([-0.01, 0.0, 0.0], (len(t), 1))
    return Trajectory(t, p, v, np.zeros_like(p), [])


def test_observation_effects_come_at_their_configured_rates():
    traj, rng = straight_flight(), np.random.default_rng(5)
    eff = ObservationEffects()
    # single drops and outliers, no bursts
    t, p, counts = observe(traj, dataclasses.replace(eff, burst_rate=0.0), 0.0, 0.0,
                           3.5, -0.2, rng)
    frames = counts['frames']
    assert frames == pytest.approx(200.0 * eff.fps, rel=0.01)
    assert counts['dropped'] / frames == pytest.approx(eff.drop_rate, rel=0.1)
    truth = np.interp(t, traj.t, traj.p[:, 0])
    off = np.linalg.norm(p - np.stack([truth, 0 * t, 0.3 + 0 * t], axis=1), axis=1)
    far = off > 0.015
    assert np.count_nonzero(far) == counts['outliers']
    assert counts['outliers'] / len(t) == pytest.approx(eff.outlier_rate, rel=0.15)
    assert np.all((off[far] >= 0.0199) & (off[far] <= 0.0601))
    # stamps: 178 Hz with 0.2 ms jitter, strictly increasing
    assert np.all(np.diff(t) > 0)
    k = np.round((t - t[0]) * eff.fps)
    resid = t - np.polyval(np.polyfit(k, t, 1), k)
    assert np.std(resid) == pytest.approx(eff.stamp_jitter, rel=0.1)
    assert np.polyfit(k, t, 1)[0] == pytest.approx(1.0 / eff.fps, rel=1e-6)
    # bursts only: gaps of 2-8 frames, starting at their rate
    t, _, counts = observe(traj, dataclasses.replace(eff, drop_rate=0.0, outlier_rate=0.0),
                           0.0, 0.0, 3.5, -0.2, np.random.default_rng(6))
    gaps = np.round(np.diff(t) * eff.fps).astype(int) - 1
    gaps = gaps[gaps > 0]
    assert gaps.min() >= 2 and np.median(gaps) >= 4
    assert len(gaps) / counts['frames'] == pytest.approx(eff.burst_rate, rel=0.2)


def test_the_meta_records_what_the_cameras_did(tmp_path):
    out = tmp_path / 'd.csv'
    meta = generate(GeneratorConfig(n=3, seed=7, truth='out-of-model'), out)
    assert json.loads((tmp_path / 'd.meta.json').read_text()) == meta
    for t in meta['trajectories']:
        assert t['observation']['dropped'] <= t['observation']['frames']
        b = t['bounces'][0]
        assert 0.75 <= b['restitution'] <= 1.0 and b['impact_speed'] > 0.5
        if t['strike'] is not None:
            assert math.isclose(t['strike']['point'][0], 0.4, abs_tol=1e-9)
