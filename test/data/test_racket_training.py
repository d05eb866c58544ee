"""The strike training data from the simulator (pp_sim.strike_dataset) read by pp_racket, and
the cascade and LWR trained on it end to end (small sets; the shipped models' figures are
in docs/RACKET.md)."""

import json

import numpy as np
import pytest

from pp_physics.contacts import racket_normal_from_angles, racket_rebound
from pp_physics.flight import acceleration
from pp_physics.params import RacketParams
from pp_racket.base import PlannerConfig
from pp_racket.strike_data import cell_of, FIELDS, load, replay, speed_setting
from pp_sim.launcher import LauncherConfig
from pp_sim.strike_dataset import generate, PRE_CALIBRATION_SPREAD, StrikeDataConfig

#: slower serves than the launcher's default, so that the cells next to the net (reached
#: by drives of slow balls only) fill fast enough for a test
FAST = StrikeDataConfig(candidates=64, launcher=LauncherConfig(
    preset_weights=(0.25, 0.25, 0.25, 0.25), dt=0.001, speed_median=5.0,
    spread=PRE_CALIBRATION_SPREAD))


@pytest.fixture(scope='module')
def sets(tmp_path_factory):
    d = tmp_path_factory.mktemp('strike')
    return (generate(2, 3100, 'fixed', d / 'train.npz', config=FAST),
            generate(1, 3101, 'fixed', d / 'val.npz', config=FAST))


def test_samples_hold_their_truth(sets):
    ds = load(sets[0])
    assert len(ds) == 18 and ds.counts_per_cell().tolist() == [2] * 9
    assert ds.seed == 3100 and speed_setting(ds) == {
        'speed_mode': 'fixed', 'racket_speed': 1.5, 'swing_direction': [1.0, 0.0, 0.0]}
    further = 0
    for i in range(len(ds)):
        s = ds.sample(i)
        ball = s.ball_params()
        assert abs(s.hit[0] - 0.4) < 2e-3
        np.testing.assert_allclose(s.racket_velocity, [1.5, 0.0, 0.0])
        np.testing.assert_allclose(s.normal, racket_normal_from_angles(*s.angles), atol=1e-12)
        v1, w1 = racket_rebound(s.v_in, s.w_in, s.normal, s.racket_velocity, RacketParams(),
                                ball)
        np.testing.assert_allclose(s.v_out, v1, atol=1e-12)
        np.testing.assert_allclose(s.w_out, w1, atol=1e-12)
        # the acceleration by central difference is the flight model's
        np.testing.assert_allclose(s.a_in, acceleration(s.v_in, s.w_in, ball), atol=2e-3)
        again = replay(s, s.normal, s.racket_velocity)
        assert again.landed
        np.testing.assert_allclose(again.landing, s.landing, atol=1e-9)
        assert again.flight_time == pytest.approx(s.flight_time, abs=1e-9)
        assert s.dz_reverse[0] == pytest.approx(s.landing[2] - s.hit[2])
        assert cell_of(s.landing[0], s.landing[1]) == s.cell
        # the low branch: a face opened a little sends the ball further
        opened = replay(s, racket_normal_from_angles(s.angles[0], s.angles[1] - 0.02),
                        s.racket_velocity)
        further += opened.landed and np.hypot(*(opened.landing - s.hit)[:2]) > \
            np.hypot(*(s.landing - s.hit)[:2])
    assert further >= len(ds) - 1
    assert sum(ds.metadata['samples_per_spin_class']) == 18


def test_generation_is_deterministic(sets, tmp_path):
    again = load(generate(1, 3101, 'fixed', tmp_path / 'again.npz', config=FAST))
    first = load(sets[1])
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(again, name), getattr(first, name))


def test_free_speed_set_moves_the_racket_along_its_normal(tmp_path):
    ds = load(generate(1, 3102, 'free', tmp_path / 'free.npz', config=FAST))
    assert ds.speed_mode == 'free'
    np.testing.assert_allclose(ds.racket_velocity, ds.normal * ds.racket_speed[:, None],
                               atol=1e-12)
    lo, hi = FAST.speed_range
    assert np.all((ds.racket_speed >= lo) & (ds.racket_speed <= hi))


def test_cascade_training_end_to_end(sets, tmp_path):
    pytest.importorskip('torch')
    from pp_racket.cascade import CascadePlanner, load_model
    from pp_racket.cascade_train import CascadeTrainConfig, train_and_save
    cfg = CascadeTrainConfig(epochs=60, learning_rates=(1e-2,), weight_decays=(0.0, 1e-4),
                             lbfgs_iterations=5, eval_every=10, landing_ablation=('1111',))
    lines = []
    meta = train_and_save(tmp_path / 'cascade.npz', sets[0], sets[1], cfg, lines.append,
                          test_seed=3102)
    assert any(line.startswith('part2 ') for line in lines)
    assert any('validation landing error 1111' in line for line in lines)
    on_disk = json.loads((tmp_path / 'cascade.json').read_text())
    assert on_disk['data']['train']['seed'] == 3100
    assert on_disk['data']['validation']['seed'] == 3101
    assert on_disk['data']['test_seed'] == 3102
    assert on_disk['parameters'] == meta['parameters'] == 478
    assert set(meta['parts']) == {'part1', 'part2', 'part3', 'part4'}
    assert all(p['tries'] == 2 for p in meta['parts'].values())
    assert 0.0 <= meta['validation_landing']['1111']['landed'] <= 1.0
    assert meta['validation_part_errors']['part1_t0_rms_ms'] > 0.0
    planner = CascadePlanner(load_model(tmp_path / 'cascade.npz'), PlannerConfig())
    s = load(sets[1]).sample(0)
    plan = planner.plan(s.request())
    assert np.all(np.isfinite(plan.normal)) and plan.flight_time > 0.0
    with pytest.raises(ValueError, match='seed'):
        train_and_save(tmp_path / 'same.npz', sets[1], sets[1], cfg)


def test_lwr_fit_end_to_end(sets, tmp_path):
    from pp_racket.lwr import fit_and_save, load_model, LwrPlanner, stored_count
    lines = []
    meta = fit_and_save(tmp_path / 'lwr.npz', sets[0], sets[1], lines.append,
                        ablation=('111',))
    assert len([line for line in lines if line.startswith('lwr part')]) == 3
    model = load_model(tmp_path / 'lwr.npz')
    assert model.n_stored == stored_count(18) == meta['stored_numbers']
    assert model.metadata['data']['validation']['seed'] == 3101
    for part in ('part1', 'part2', 'part3'):
        assert meta['parts'][part]['bandwidth'] > 0.0
    planner = LwrPlanner(model, PlannerConfig())
    s = load(sets[0]).sample(3)
    plan = planner.plan(s.request())
    assert np.all(np.isfinite(plan.normal))
