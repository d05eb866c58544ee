"""The cascade planner: its numpy inference against a plain reference and torch, its
parameter count, the ablation by truth, the speed-setting check and the shipped models."""

import subprocess
import sys

import numpy as np
import pytest

from pp_common.config import find_config_file
from pp_racket.base import NoSolution, PlannerConfig, SPEED_FREE, StrikeRequest
from pp_racket.cascade import (CascadeModel, CascadePlanner, Dense, HIDDEN, load_model, make,
                               make_spin, parameter_count, Recurrent, save_model)
from pp_racket.registry import make_planner
from pp_racket.strike_data import FIELDS, StrikeSample

FIXED = {'speed_mode': 'fixed', 'racket_speed': 1.5, 'swing_direction': [1.0, 0.0, 0.0]}
FREE = {'speed_mode': 'free', 'speed_range': [0.25, 4.0]}


def dense(rng, n_in, hidden, n_out, x_mean, x_scale, y_mean, y_scale):
    return Dense(rng.normal(0, 0.6, (n_in, hidden)), rng.normal(0, 0.3, hidden),
                 rng.normal(0, 0.6, (hidden, n_out)), rng.normal(0, 0.1, n_out),
                 x_mean, x_scale, y_mean, y_scale)


def random_model(seed=0, hidden=HIDDEN, meta=FIXED):
    """A cascade with random weights and plausible normalizations (SI units)."""
    rng = np.random.default_rng(seed)
    h1, h2, h3, h4 = hidden
    outs = 3 if meta['speed_mode'] == 'free' else 2
    spin = ([0.0] * 3, [150.0] * 3) if meta.get('inputs') == 'spin' else ([], [])
    part1 = dense(rng, 7 + len(spin[0]), h1, 1, [1.7, 0.0, -0.2, -5.0, 0.0, 1.0, -10.0] + spin[0],
                  [0.4, 0.4, 0.1, 1.5, 0.5, 0.6, 3.0] + spin[1], [0.5], [0.15])
    part2 = Recurrent(rng.normal(0, 0.5, (3, h2)), rng.normal(0, 0.25, (h2, h2)),
                      rng.normal(0, 0.2, h2), rng.normal(0, 0.5, (h2, 1)), rng.normal(0, 0.1, 1),
                      [0.1, 0.3, -10.0], [0.15, 0.2, 3.0])
    part3 = dense(rng, 2, h3, 1, [0.05, 0.05], [0.05, 0.02], [1.5], [1.0])
    part4 = dense(rng, 7 + len(spin[0]), h4, outs,
                  [-5.0, 0.0, 1.0, 4.5, 0.0, 1.5, -10.0] + spin[0],
                  [1.5, 0.5, 0.6, 1.0, 0.8, 1.0, 3.0] + spin[1], [0.0, -0.2, 3.0][:outs],
                  [0.3, 0.3, 0.3][:outs])
    return CascadeModel(part1, part2, part3, part4, dict(meta))


def reference_plan(model, hit, v_in, a_z, target, r=0.02):
    """Paper 004's cascade computed plainly, step by step (no folding)."""
    def mlp(part, x):
        xn = (np.asarray(x) - part.x_mean) / part.x_scale
        return (np.tanh(xn @ part.w1 + part.b1) @ part.w2 + part.b2) * part.y_scale \
            + part.y_mean
    d = np.array(target) + [0.0, 0.0, r] - hit
    t0 = mlp(model.part1, np.r_[d, v_in, a_z])[0]
    p2 = model.part2
    dz, state = d[2], np.zeros(p2.hidden)
    for step in range(1, 10):
        t_prev = t0 * (10 - (step - 1)) / 10
        u = (np.array([dz, t_prev, a_z]) - p2.x_mean) / p2.x_scale
        state = np.maximum(u @ p2.wx + state @ p2.wh + p2.b, 0.0)
        dz = (state @ p2.wo + p2.bo)[0] * p2.x_scale[0] + p2.x_mean[0]
    v_oz = mlp(model.part3, [dz, t0 / 10])[0]
    v_out = np.array([d[0] / t0, d[1] / t0, v_oz])
    return t0, dz, v_out, mlp(model.part4, np.r_[v_in, v_out, a_z])


REQUESTS = [((0.4, 0.1, 0.25), (-5.0, 0.2, 1.3), -12.0, (2.05, 0.0, 0.0)),
            ((0.4, -0.3, 0.18), (-7.0, 0.5, 0.9), -7.5, (1.6, 0.5, 0.0)),
            ((0.4, 0.4, 0.3), (-3.5, -0.4, 1.8), -10.0, (2.5, -0.5, 0.0))]


@pytest.mark.parametrize('hit, v_in, a_z, target', REQUESTS)
def test_plan_matches_the_plain_reference(hit, v_in, a_z, target):
    model = random_model(1)
    planner = CascadePlanner(model, PlannerConfig())
    plan = planner.plan(StrikeRequest(hit_point=hit, ball_velocity=v_in, target=target,
                                      ball_acceleration_z=a_z))
    t0, _, v_out, angles = reference_plan(model, np.array(hit), np.array(v_in), a_z, target)
    assert plan.flight_time == pytest.approx(t0, abs=1e-12)
    np.testing.assert_allclose(plan.outgoing_velocity, v_out, atol=1e-12)
    np.testing.assert_allclose(plan.angles, angles, atol=1e-12)
    np.testing.assert_allclose(plan.racket_velocity, [1.5, 0.0, 0.0])
    np.testing.assert_allclose(plan.predicted_landing, target)


def test_recurrent_fast_path_matches_the_batch():
    p2 = random_model(2).part2
    rng = np.random.default_rng(3)
    dz0, t0, a_z = rng.uniform(-0.3, 0.0, 20), rng.uniform(0.25, 1.2, 20), rng.uniform(-15, -5, 20)
    batch = p2.run(dz0, t0, a_z)
    np.testing.assert_allclose(batch[:, 0], dz0)
    fast = [p2.last(a, b, c) for a, b, c in zip(dz0, t0, a_z)]
    np.testing.assert_allclose(batch[:, -1], fast, atol=1e-12)


def test_inference_matches_torch():
    torch = pytest.importorskip('torch')
    from pp_racket.cascade_train import rnn_forward
    model = random_model(4)
    p1, p2 = model.part1, model.part2
    rng = np.random.default_rng(5)
    x = rng.normal(p1.x_mean, p1.x_scale, (30, 7))
    lin = torch.nn.functional.linear
    t = torch.tensor((x - p1.x_mean) / p1.x_scale)
    ref = lin(torch.tanh(lin(t, torch.tensor(p1.w1.T), torch.tensor(p1.b1))),
              torch.tensor(p1.w2.T), torch.tensor(p1.b2)).numpy() * p1.y_scale + p1.y_mean
    np.testing.assert_allclose(p1(x), ref, atol=1e-12)
    dz0, t0, a_z = rng.uniform(-0.3, 0.0, 30), rng.uniform(0.25, 1.2, 30), rng.uniform(-15, -5, 30)
    times = t0[:, None] * (10 - np.arange(10)) / 10
    m, s = p2.x_mean, p2.x_scale
    params = [torch.tensor(a) for a in (p2.wx, p2.wh, p2.b, p2.wo, p2.bo)]
    # the training forward pass (folded) and a plain torch Elman loop agree with numpy
    folded = rnn_forward(torch, params, torch.tensor((dz0 - m[0]) / s[0]),
                         torch.tensor((times - m[1]) / s[1]),
                         torch.tensor((a_z - m[2]) / s[2])).numpy() * s[0] + m[0]
    y, state, plain = torch.tensor((dz0 - m[0]) / s[0]), torch.zeros(30, p2.hidden), []
    state = state.double()
    for step in range(1, 10):
        u = torch.stack([y, torch.tensor((times[:, step - 1] - m[1]) / s[1]),
                         torch.tensor((a_z - m[2]) / s[2])], 1)
        state = torch.relu(u @ params[0] + state @ params[1] + params[2])
        y = (state @ params[3] + params[4])[:, 0]
        plain.append(y.numpy() * s[0] + m[0])
    numpy_run = p2.run(dz0, t0, a_z)[:, 1:]
    np.testing.assert_allclose(numpy_run, np.column_stack(plain), atol=1e-12)
    np.testing.assert_allclose(numpy_run, folded, atol=1e-12)


def test_parameter_count_formula():
    assert parameter_count() == 82 + 205 + 49 + 142 == 478
    assert parameter_count(free_speed=True) == 478 + 15
    assert parameter_count(spin_input=True) == 478 + 3 * 9 + 3 * 14
    assert random_model(6, meta=dict(FIXED, inputs='spin')).n_parameters == 547
    for hidden in (HIDDEN, (5, 7, 3, 4)):
        for meta in (FIXED, FREE):
            model = random_model(6, hidden, meta)
            assert model.n_parameters == parameter_count(hidden, meta is FREE)
            assert CascadePlanner(model, PlannerConfig(speed_mode=meta['speed_mode'])) \
                .parameter_count() == model.n_parameters


def test_the_spin_variant_reads_the_requests_spin():
    planner = CascadePlanner(random_model(12, meta=dict(FIXED, inputs='spin')), PlannerConfig())
    base = dict(hit_point=(0.4, 0.0, 0.22), ball_velocity=(-5.0, 0.0, 1.2),
                target=(2.0, 0.1, 0.0), ball_acceleration_z=-11.0)
    unknown = planner.plan(StrikeRequest(**base))
    zero = planner.plan(StrikeRequest(**base, ball_spin=(0.0, 0.0, 0.0)))
    side = planner.plan(StrikeRequest(**base, ball_spin=(0.0, 0.0, 200.0)))
    np.testing.assert_array_equal(unknown.normal, zero.normal)      # unknown spin: zero
    assert abs(side.angles[0] - zero.angles[0]) > 1e-3
    with pytest.raises(ValueError, match='inputs'):
        random_model(12, meta=dict(FIXED, inputs='colour'))


def truth_sample(seed=7):
    rng = np.random.default_rng(seed)
    row = {k: (rng.normal(size=shape) if shape else float(rng.normal()))
           for k, (shape, _) in FIELDS.items()}
    row.update(spin_class=1, cell=4, flight_time=0.45, racket_speed=2.2,
               hit=np.array([0.4, 0.1, 0.22]), landing=np.array([2.1, -0.2, 0.02]),
               v_in=np.array([-5.0, 0.1, 1.2]), angles=np.array([0.12, -0.31]))
    return StrikeSample(**row)


def test_all_truth_gives_the_samples_racket():
    s = truth_sample()
    fixed = CascadePlanner(random_model(8), PlannerConfig())
    plan = fixed.plan(s.request(), truth=s, parts='0000')
    np.testing.assert_allclose(plan.angles, s.angles, atol=1e-12)
    assert plan.flight_time == s.flight_time
    np.testing.assert_allclose(plan.outgoing_velocity,
                               [(2.1 - 0.4) / 0.45, (-0.2 - 0.1) / 0.45, s.v_out[2]])
    free = CascadePlanner(random_model(8, meta=FREE), PlannerConfig(speed_mode=SPEED_FREE))
    plan = free.plan(s.request(), truth=s, parts='0000')
    np.testing.assert_allclose(plan.racket_velocity, 2.2 * plan.normal)
    # a Part replaced by the truth changes what follows; the full cascade ignores the truth
    net = free.plan(s.request())
    assert free.plan(s.request(), truth=s, parts='1111').angles == pytest.approx(net.angles)
    assert free.plan(s.request(), truth=s, parts='0111').flight_time == s.flight_time
    assert free.plan(s.request(), truth=s, parts='0001').outgoing_velocity[2] == s.v_out[2]


def test_bad_ablation_and_limits():
    s = truth_sample()
    planner = CascadePlanner(random_model(9), PlannerConfig())
    with pytest.raises(ValueError, match='parts'):
        planner.plan(s.request(), truth=s, parts='012')
    with pytest.raises(ValueError, match='truth'):
        planner.plan(s.request(), parts='0111')
    slow = CascadePlanner(random_model(9, meta=FREE),
                          PlannerConfig(speed_mode=SPEED_FREE, racket_speed=0.0,
                                        max_racket_speed=0.01))
    with pytest.raises(NoSolution, match='speed'):
        slow.plan(s.request(), truth=s, parts='0000')


def test_a_model_refuses_another_racket_speed():
    model = random_model(10)
    with pytest.raises(ValueError, match='racket_speed'):
        CascadePlanner(model, PlannerConfig(racket_speed=2.0))
    with pytest.raises(ValueError, match='speed_mode'):
        CascadePlanner(model, PlannerConfig(speed_mode=SPEED_FREE))
    with pytest.raises(ValueError, match='swing_direction'):
        CascadePlanner(model, PlannerConfig(swing_direction=(1.0, 0.3, 0.0)))
    with pytest.raises(ValueError, match='speed_mode'):
        CascadePlanner(random_model(10, meta=FREE), PlannerConfig())


def test_model_file_round_trip(tmp_path):
    model = random_model(11, meta=FREE)
    path = save_model(model, tmp_path / 'm.npz')
    assert (tmp_path / 'm.json').is_file()
    back = load_model(path)
    assert back.metadata['parameters'] == model.n_parameters == 493
    req = StrikeRequest(hit_point=(0.4, 0.0, 0.2), ball_velocity=(-5.0, 0.0, 1.0),
                        target=(2.0, 0.2, 0.0), ball_acceleration_z=-11.0)
    config = PlannerConfig(speed_mode=SPEED_FREE, max_racket_speed=100.0)
    a = CascadePlanner(model, config).plan(req)
    b = CascadePlanner(back, config).plan(req)
    np.testing.assert_array_equal(a.normal, b.normal)
    with pytest.raises(ValueError, match='npz'):
        save_model(model, tmp_path / 'm.bin')
    np.savez(tmp_path / 'bad.npz', metadata=np.array('{"format": "x"}'))
    with pytest.raises(ValueError, match='format'):
        load_model(tmp_path / 'bad.npz')


@pytest.mark.parametrize('name', ['models/cascade_paper.npz', 'models/cascade_free.npz',
                                  'models/cascade_spin.npz'])
def test_shipped_models_are_there(name):
    path = find_config_file(name)                 # fails (not skips) when missing
    assert path.with_suffix('.json').is_file()
    assert path.stat().st_size < 1_000_000
    model = load_model(path)
    assert model.hidden == HIDDEN
    meta = model.metadata
    assert meta['data']['train']['seed'] != meta['data']['validation']['seed']
    assert meta['data']['train']['n'] == meta['data']['validation']['n'] == 900
    assert model.n_parameters == parameter_count(free_speed=meta['speed_mode'] == 'free',
                                                 spin_input=model.inputs == 'spin')


def test_shipped_planner_returns_the_ball_forward():
    """The shipped fixed-speed cascade, asked for the grid's centre from a typical ball,
    turns the face toward the opponent and plans a flight of a plausible duration."""
    planner = make_planner('cascade_paper', PlannerConfig())
    assert planner.parameter_count() == 478 and planner.name == 'cascade_paper'
    plan = planner.plan(StrikeRequest(hit_point=(0.4, 0.0, 0.25), ball_velocity=(-5.0, 0.0, 1.5),
                                      target=(2.055, 0.0, 0.0), ball_acceleration_z=-10.5))
    assert plan.normal[0] > 0.7
    assert 0.25 < plan.flight_time < 1.0
    assert plan.outgoing_velocity[0] > 1.5
    free = make(PlannerConfig(speed_mode=SPEED_FREE))
    assert free.parameter_count() == 493
    spin = make_spin(PlannerConfig())
    assert spin.parameter_count() == 547 and spin.model.inputs == 'spin'
    assert spin.plan(StrikeRequest(hit_point=(0.4, 0.0, 0.25), ball_velocity=(-5.0, 0.0, 1.5),
                                   target=(2.055, 0.0, 0.0), ball_acceleration_z=-10.5,
                                   ball_spin=(0.0, -150.0, 0.0))).normal[0] > 0.7
    with pytest.raises(ValueError, match='racket_speed'):
        make(PlannerConfig(racket_speed=3.0))


def test_missing_model_file_fails_clearly(tmp_path, monkeypatch):
    from pp_common import config as config_module
    monkeypatch.setattr(config_module, 'candidates', lambda: [('test', tmp_path)])
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match='cascade_paper.npz'):
        make(PlannerConfig())


NO_TORCH = '''
import sys
sys.modules['torch'] = None
from pp_racket.base import PlannerConfig, StrikeRequest
from pp_racket.registry import make_planner
import pp_racket.cascade_train
import pp_racket.distill_train
req = StrikeRequest(hit_point=(0.4, 0.0, 0.25), ball_velocity=(-5.0, 0.0, 1.5),
                    target=(2.0, 0.0, 0.0), ball_acceleration_z=-10.0)
for name in ('cascade_paper', 'lwr'):
    make_planner(name, PlannerConfig()).plan(req)
make_planner('cascade', PlannerConfig(speed_mode='free')).plan(req)
assert 'torch' not in [m.split('.')[0] for m, v in sys.modules.items() if v is not None]
print('planned without torch')
'''


def test_planners_need_no_torch():
    res = subprocess.run([sys.executable, '-c', NO_TORCH], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'planned without torch' in res.stdout
