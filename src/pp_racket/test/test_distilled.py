"""The distilled cascade's inference (pp_racket.distilled): the model file, the folded
normalization, the closed-form inversion in plain floats (k_e at the impact speed), the
racket as an input, what it refuses; and its trainer on a small problem (torch)."""

import math

import numpy as np
import pytest

from pp_common.config import find_config_file
from pp_common.model_files import save_model_file
from pp_physics.contacts import racket_rebound
from pp_physics.params import RACKET_PRESETS, RacketParams
from pp_racket.base import NoSolution, PlannerConfig, RacketPlan, SPEED_FREE, StrikeRequest
from pp_racket.distilled import (DistilledCascadePlanner, DistilledModel, features, INPUTS,
                                 load_model, make, NET_CLEARANCE, NET_INPUTS, net_rows,
                                 NET_OUTPUTS, PLAN_INPUTS, prior, RACKET_INPUTS,
                                 RACKET_RANGE, racket_features, racket_of, save_model)
from pp_racket.impact import invert_free
from pp_racket.outgoing import aim_point, flight_time_for_net_height, seed_velocity
from pp_racket.registry import make_planner

FREE = PlannerConfig(speed_mode=SPEED_FREE)
WORN = PlannerConfig(speed_mode=SPEED_FREE, racket=RACKET_PRESETS['worn'])
N_IN = len(NET_INPUTS)
REQ = StrikeRequest(hit_point=(0.4, 0.05, 0.25), ball_velocity=(-5.0, 0.3, 1.5),
                    target=(2.0, 0.2, 0.0), ball_spin=(10.0, -120.0, 30.0))


def request_row(req: StrikeRequest) -> np.ndarray:
    return features(req.hit_point, req.target, req.ball_velocity,
                    req.ball_spin if req.ball_spin is not None else np.zeros(3))


def plan_row(req: StrikeRequest, racket: RacketParams = FREE.racket) -> np.ndarray:
    return np.concatenate([request_row(req), racket_features(racket)[None, :]], axis=1)


def constant_model(plan, req: StrikeRequest = REQ, hidden=4) -> DistilledModel:
    """A net whose plan for `req` is `plan` (v1 x, y, z, flight time, apex): zero output
    weights, its output bias the correction of req's closed-form flight."""
    rng = np.random.default_rng(0)
    _, y = net_rows(plan_row(req), np.asarray([plan], float))
    w0 = rng.normal(size=(len(NET_INPUTS), hidden))
    return DistilledModel([(w0, np.zeros(hidden)), (np.zeros((hidden, len(NET_OUTPUTS))),
                                                    np.zeros(len(NET_OUTPUTS)))],
                          np.zeros(len(NET_INPUTS)), np.ones(len(NET_INPUTS)), y[0],
                          np.ones(len(NET_OUTPUTS)), {'note': 'test'})


def test_the_closed_form_flight_is_the_teachers():
    ball, table = FREE.ball, FREE.table
    rng = np.random.default_rng(3)
    rows = []
    for _ in range(20):
        req = StrikeRequest(hit_point=(rng.uniform(0.1, 0.6), rng.uniform(-0.5, 0.5),
                                       rng.uniform(0.1, 0.5)),
                            ball_velocity=(-5.0, 0.0, 1.0),
                            target=(rng.uniform(1.45, 2.7), rng.uniform(-0.7, 0.7), 0.0))
        p2 = aim_point(req.target, ball)
        t = flight_time_for_net_height(req.hit_point, p2, table.net_height + NET_CLEARANCE,
                                       ball, table)
        want = [t, *seed_velocity(req.hit_point, p2, t, ball)]
        got = prior(request_row(req), ball, table)[0]
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12)
        rows.append((req, want))
    # the planner's float path computes the same: a zero correction gives the prior's v1
    for req, want in rows[:5]:
        zero = DistilledModel([(np.zeros((len(NET_INPUTS), 3)), np.zeros(3)),
                               (np.zeros((3, 5)), np.array([0.0, 0.0, 0.0, 0.0, 0.3]))],
                              np.zeros(len(NET_INPUTS)), np.ones(len(NET_INPUTS)),
                              np.zeros(5), np.ones(5))
        try:
            plan = DistilledCascadePlanner(zero, FREE).plan(req)
        except NoSolution:
            continue
        assert np.allclose(plan.outgoing_velocity, want[1:], rtol=1e-12)
        assert plan.flight_time == pytest.approx(want[0], rel=1e-12)


LIVELY = PlannerConfig(speed_mode=SPEED_FREE, racket=RacketParams(k_e=0.88, k_v=0.3, k_w=1125.0,
                                                                  k_e_slope=0.01))


@pytest.mark.parametrize('config', [FREE, WORN, LIVELY], ids=['nominal', 'worn', 'lively'])
def test_the_racket_turns_the_ball_into_the_nets_outgoing_velocity(config):
    """Eq. 2 inverted exactly for the config's racket, k_e at the impact speed
    (pp_racket.impact.free_speed) included."""
    v1 = np.array([5.5, 0.8, 1.9])
    plan = DistilledCascadePlanner(constant_model([*v1, 0.45, 0.3]), config).plan(REQ)
    out, _ = racket_rebound(REQ.ball_velocity, REQ.ball_spin, plan.normal,
                            plan.racket_velocity, config.racket, config.ball)
    assert np.allclose(out, v1, atol=1e-9)           # Eq. 2 inverted exactly
    ref = invert_free(REQ.ball_velocity, REQ.ball_spin, v1, config.racket, config.ball)
    assert np.allclose(plan.normal, ref.normal)
    assert np.allclose(plan.racket_velocity, ref.racket_velocity)
    assert math.isclose(float(np.linalg.norm(plan.normal)), 1.0, abs_tol=1e-12)
    assert plan.flight_time == 0.45 and plan.apex_height == 0.3
    assert plan.predicted_landing.tolist() == [2.0, 0.2, 0.0]


def test_normalization_is_folded_into_the_weights():
    rng = np.random.default_rng(1)
    weights = [(rng.normal(size=(N_IN, 8)), rng.normal(size=8)),
               (rng.normal(size=(8, 6)), rng.normal(size=6)),
               (rng.normal(size=(6, 5)), rng.normal(size=5))]
    xm, xs = rng.normal(size=N_IN), rng.uniform(0.5, 2.0, N_IN)
    ym, ys = rng.normal(size=5), rng.uniform(0.5, 2.0, 5)
    m = DistilledModel(weights, xm, xs, ym, ys)
    x = rng.normal(size=(3, N_IN))
    h = (x - xm) / xs
    for w, b in weights[:-1]:
        h = np.tanh(h @ w + b)
    want = (h @ weights[-1][0] + weights[-1][1]) * ys + ym
    assert np.allclose(m(x), want, atol=1e-12)
    assert m.n_parameters == N_IN * 8 + 8 + 8 * 6 + 6 + 6 * 5 + 5


def test_model_file_round_trip_and_bad_files(tmp_path):
    m = constant_model([5.0, 0.0, 2.0, 0.4, 0.3])
    path = save_model(m, tmp_path / 'm.npz')
    back = load_model(path)
    assert back.n_parameters == m.n_parameters and back.metadata['note'] == 'test'
    assert back.metadata['layers'] == [4] and path.with_suffix('.json').is_file()
    assert np.allclose(back(np.ones(N_IN)), m(np.ones(N_IN)))
    assert back.metadata['inputs'] == list(NET_INPUTS)
    np.savez(tmp_path / 'bad.npz', metadata=np.array('{"format": "x"}'))
    with pytest.raises(ValueError, match='format'):
        load_model(tmp_path / 'bad.npz')
    with pytest.raises(ValueError, match='shapes'):
        DistilledModel([(np.zeros((15, 4)), np.zeros(4)), (np.zeros((4, 5)), np.zeros(5))],
                       np.zeros(15), np.ones(15), np.zeros(5), np.ones(5))
    with pytest.raises(ValueError, match='finite'):
        DistilledModel([(np.full((N_IN, 5), np.nan), np.zeros(5))], np.zeros(N_IN),
                       np.ones(N_IN), np.zeros(5), np.ones(5))


def test_a_model_without_the_racket_inputs_is_refused(tmp_path):
    """A pp-distilled-cascade/1 file (15 inputs, no racket): one clear line, no planner."""
    arrays = {'w0': np.zeros((15, 4)), 'b0': np.zeros(4), 'w1': np.zeros((4, 5)),
              'b1': np.zeros(5), 'x_mean': np.zeros(15), 'x_scale': np.ones(15),
              'y_mean': np.zeros(5), 'y_scale': np.ones(5)}
    meta = {'inputs': list(INPUTS) + ['prior_t', 'prior_vx', 'prior_vy', 'prior_vz'],
            'outputs': list(NET_OUTPUTS), 'layers': [4]}
    path = save_model_file(tmp_path / 'old.npz', arrays, meta, 'pp-distilled-cascade/1')
    with pytest.raises(ValueError, match=r'pp-distilled-cascade/1.*racket.*pp train cascade'
                       ) as exc:
        load_model(path)
    assert '\n' not in str(exc.value) and str(path) in str(exc.value)
    # a /2 file whose inputs lack the racket is refused too
    path = save_model_file(tmp_path / 'mixed.npz', arrays, meta, 'pp-distilled-cascade/2')
    with pytest.raises(ValueError, match='inputs/outputs'):
        load_model(path)


@pytest.mark.parametrize('change, reason', [
    ({'target': (1.0, 0.0, 0.0)}, 'opponent half'),
    ({'hit_point': (1.6, 0.0, 0.3)}, 'robot side'),
    ({'hit_point': (0.4, 0.0, 0.01)}, 'inside the table'),
])
def test_what_it_refuses_before_the_net(change, reason):
    planner = DistilledCascadePlanner(constant_model([5.5, 0.0, 1.9, 0.45, 0.3]), FREE)
    args = dict(hit_point=REQ.hit_point, ball_velocity=REQ.ball_velocity, target=REQ.target)
    args.update(change)
    with pytest.raises(NoSolution, match=reason):
        planner.plan(StrikeRequest(**args))


def test_what_it_refuses_after_the_net():
    with pytest.raises(NoSolution, match='apex limit'):
        DistilledCascadePlanner(constant_model([5.5, 0.0, 1.9, 0.45, 0.51]), FREE).plan(REQ)
    with pytest.raises(NoSolution, match='over the limit'):       # 25 m/s out: > 8 m/s
        DistilledCascadePlanner(constant_model([25.0, 0.0, 3.0, 0.2, 0.3]), FREE).plan(REQ)
    with pytest.raises(NoSolution, match='approach'):   # the ball slowed, not turned back
        DistilledCascadePlanner(constant_model([-4.0, 0.3, 1.5, 0.45, 0.3]), FREE).plan(REQ)
    with pytest.raises(ValueError, match='free speed'):
        DistilledCascadePlanner(constant_model([5.5, 0.0, 1.9, 0.45, 0.3]), PlannerConfig())


def test_a_request_without_spin_plans_as_zero_spin():
    bare = StrikeRequest(hit_point=REQ.hit_point, ball_velocity=REQ.ball_velocity,
                         target=REQ.target)
    planner = DistilledCascadePlanner(constant_model([5.5, 0.8, 1.9, 0.45, 0.3], bare), FREE)
    zero = StrikeRequest(hit_point=REQ.hit_point, ball_velocity=REQ.ball_velocity,
                         target=REQ.target, ball_spin=(0.0, 0.0, 0.0))
    assert np.allclose(planner.plan(bare).normal, planner.plan(zero).normal)


def test_trusted_plan_is_the_validated_one():
    a = RacketPlan(np.array([1.0, 0.0, 0.0]), np.array([2.0, 0.0, 0.0]),
                   np.array([5.0, 0.0, 1.0]), np.array([2.0, 0.0, 0.0]), 0.4, 0.3)
    b = RacketPlan.trusted(np.array([1.0, 0.0, 0.0]), np.array([2.0, 0.0, 0.0]),
                           np.array([5.0, 0.0, 1.0]), np.array([2.0, 0.0, 0.0]), 0.4, 0.3)
    for key in ('normal', 'racket_velocity', 'outgoing_velocity', 'predicted_landing'):
        assert np.array_equal(getattr(a, key), getattr(b, key))
    assert (a.flight_time, a.apex_height) == (b.flight_time, b.apex_height)
    assert a.angles == b.angles


def test_features_order():
    x = features(REQ.hit_point, REQ.target, REQ.ball_velocity, REQ.ball_spin)
    assert x.shape == (1, len(INPUTS))
    assert x[0].tolist() == [0.4, 0.05, 0.25, 2.0, 0.2, -5.0, 0.3, 1.5, 10.0, -120.0, 30.0]
    assert PLAN_INPUTS == INPUTS + RACKET_INPUTS and NET_INPUTS[:len(PLAN_INPUTS)] == PLAN_INPUTS
    worn = RACKET_PRESETS['worn']
    assert racket_features(worn).tolist() == [0.702, 0.52, -0.015]
    assert racket_of(racket_features(worn)) == worn            # k_w tied to k_v
    for key, (lo, hi) in RACKET_RANGE.items():                  # the worn racket is inside
        assert lo < getattr(worn, key) < hi and lo < getattr(FREE.racket, key) < hi
    with pytest.raises(ValueError, match='PLAN_INPUTS'):
        net_rows(request_row(REQ))


def test_the_shipped_model_is_there_and_plans_a_drive():
    path = find_config_file('models/cascade_distilled.npz')     # fails when missing
    assert path.with_suffix('.json').is_file() and path.stat().st_size < 1_000_000
    planner = make_planner('cascade', FREE)
    assert planner.name == 'cascade' and planner.parameter_count() == make(
        FREE).model.n_parameters > 0
    plan = planner.plan(REQ)
    assert plan.normal[0] > 0.5 and 0.2 < plan.flight_time < 1.0
    assert 0.2 < plan.apex_height <= FREE.max_apex_height
    assert load_model(path).metadata['inputs'][11:14] == list(RACKET_INPUTS)


def test_the_plan_follows_the_configs_racket():
    """The racket is an input: told the worn racket (less restitution, more grip) the
    shipped cascade swings faster, and each plan makes its own outgoing ball under its own
    racket (Eq. 2 inverted exactly)."""
    nominal, worn = make(FREE).plan(REQ), make(WORN).plan(REQ)
    speed = [float(np.linalg.norm(p.racket_velocity)) for p in (nominal, worn)]
    assert speed[1] > speed[0] + 0.1, speed
    assert not np.allclose(nominal.normal, worn.normal, atol=1e-3)
    for plan, config in ((nominal, FREE), (worn, WORN)):
        out, _ = racket_rebound(REQ.ball_velocity, REQ.ball_spin, plan.normal,
                                plan.racket_velocity, config.racket, config.ball)
        assert np.allclose(out, plan.outgoing_velocity, atol=1e-9)
    # the net's outgoing ball moves with the racket too (its spin after the impact)
    assert not np.allclose(nominal.outgoing_velocity, worn.outgoing_velocity, atol=1e-4)


def test_the_trainer_fits_a_smooth_map():
    """A small net learns plans y = f(x) (smooth functions of the request) to a few
    percent of their spread."""
    pytest.importorskip('torch')
    from pp_racket.distill_train import DistillTrainConfig, fine_tune, train
    rng = np.random.default_rng(2)

    def rows(n):
        lo = [0.2, -0.5, 0.1, 1.45, -0.7, -8.0, -1.0, 0.0, -100.0, -200.0, -50.0, 0.62, 0.28,
              -0.025]
        hi = [0.6, 0.5, 0.5, 2.7, 0.7, -3.0, 1.0, 2.5, 100.0, 200.0, 50.0, 0.9, 0.62, 0.01]
        return rng.uniform(lo, hi, size=(n, len(PLAN_INPUTS)))

    def f(x):
        return np.stack([2.0 * x[:, 3] + 0.1 * x[:, 5], np.sin(x[:, 4]) + x[:, 12],
                         1.0 + x[:, 2] * x[:, 7] + 10.0 * x[:, 13], 0.4 + 0.1 * x[:, 4],
                         0.3 + 0.05 * np.tanh(x[:, 9] / 100)], axis=1)
    x, xv = rows(2000), rows(300)
    cfg = DistillTrainConfig(layers=(16,), epochs=60, batch=128, learning_rate=1e-2)
    model = train(x, f(x), xv, f(xv), cfg)
    xn, yn = net_rows(xv, f(xv))           # the net learns the closed-form flight's error
    err = np.abs(model(xn) - yn).mean(axis=0) / f(xv).std(axis=0)
    assert np.all(err < 0.15), err
    assert model.metadata['train']['rows'] == 2000
    tuned = fine_tune(model, x, f(x), xv, f(xv), epochs=10, config=cfg)
    assert np.abs(tuned(xn) - yn).mean() <= np.abs(model(xn) - yn).mean() * 1.05
