"""The ANN predictors on simulated flights: training set, training (torch), shipped models.

These need the simulator (pp_sim.dataset), so they live here rather than in pp_predict's own
tests; the training tests need torch and are skipped without it, the others are not.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pp_common.trajectory_io import read_trajectories
from pp_predict.ann.fit import torch_forward
from pp_predict.ann.model import load_model, save_model
from pp_predict.ann.poly import bounce_time, poly_position_descending, strike_time
from pp_predict.ann.predictor import ANN_PREDICTORS, AnnPredictor
from pp_predict.ann.train import train, train_and_save
from pp_predict.ann.train_config import TrainConfig
from pp_predict.ann.training_set import build_training_set
from pp_predict.base import Predictor
from pp_predict.evaluate import find_reference
from pp_sim.dataset import GeneratorConfig, generate

TINY = TrainConfig(max_iterations=4, hidden1=(4,), hidden2=(5,), seed=3, with_time=True)


@pytest.fixture(scope='module')
def torch():
    """torch, for the training tests only (inference is numpy)."""
    return pytest.importorskip('torch')


@pytest.fixture(scope='module')
def train_csv(tmp_path_factory) -> Path:
    """A small simulated training set (training seeds are 1000 and up)."""
    out = tmp_path_factory.mktemp('ann') / 'train.csv'
    generate(GeneratorConfig(n=40, seed=1003), out)
    return out


@pytest.fixture(scope='module')
def test_flights(tmp_path_factory):
    """Simulated held-out flights (test seeds are 2000 and up)."""
    out = tmp_path_factory.mktemp('ann_test') / 'test.csv'
    generate(GeneratorConfig(n=24, seed=2024), out)
    return read_trajectories(out)


@pytest.fixture(scope='module')
def data(train_csv):
    return build_training_set(read_trajectories(train_csv))


def test_training_set(data):
    n = len(data)
    assert n >= 25
    assert data.inputs.shape == (n, 40) and data.net_inputs(False).shape == (n, 30)
    assert data.pre.shape == data.post.shape == (n, 7) and data.strike.shape == (n, 6)
    # inputs: times since the first observation, positions as observed
    x = data.inputs.reshape(n, 10, 4)
    assert np.all(x[:, 0, 3] == 0.0) and np.all(np.diff(x[:, :, 3], axis=1) > 0)
    assert np.all(x[:, :, 0] > 2.0)
    # moving toward the robot, bouncing after the inputs and before the strike
    assert np.all(data.pre[:, 0] < 0) and np.all(data.post[:, 0] < 0)
    tb = np.array([bounce_time(c) for c in data.pre])
    assert np.all(tb > x[:, -1, 3]) and np.median(data.strike[:, 0] - tb) > 0.02


@pytest.mark.usefixtures('torch')
def test_training_is_reproducible(data):
    a, meta_a = train(data, TINY)
    b, meta_b = train(data, TINY)
    for na, nb in zip(a.nets, b.nets):
        for wa, wb in zip(na.weights + na.biases, nb.weights + nb.biases):
            assert np.array_equal(wa, wb)
    assert meta_a['nets']['net1']['runs'][0]['history'] == \
        meta_b['nets']['net1']['runs'][0]['history']
    c, _ = train(data, dataclasses.replace(TINY, seed=4))
    assert not np.array_equal(a.nets[0].weights[0], c.nets[0].weights[0])
    assert meta_a['inputs'] == 40 and meta_a['sizes'] == [[40, 4, 7], [7, 5, 7]]
    assert meta_a['n_trajectories'] == len(data) and meta_a['training_time_s'] > 0


@pytest.mark.parametrize('kw', [{}, {'residual': True, 'with_time': False},
                                {'loss': 'positions', 'net2_input': 'net1'},
                                {'optimizer': 'adam_lbfgs', 'adam_iterations': 5,
                                 'lbfgs_iterations': 2, 'hidden1': (6, 5)}])
def test_numpy_forward_equals_torch(torch, data, kw):
    model, _ = train(data, dataclasses.replace(TINY, **kw))
    x = data.net_inputs(model.with_time)
    for net, xi in zip(model.nets, (x, model.nets[0](x))):
        theta = torch.as_tensor(np.concatenate(
            [a.reshape(-1) for wb in zip(net.weights, net.biases) for a in wb]))
        xn = (xi - net.x_mean) / net.x_scale
        y = torch_forward(theta, torch.as_tensor(xn), net.sizes).numpy()
        if net.skip is not None:
            y = y + xn @ net.skip
        assert np.allclose(net(xi), y * net.y_scale + net.y_mean, rtol=1e-10, atol=1e-10)
        # one row at a time (the predictor's path) gives the same
        assert np.allclose(net(xi[0]), net(xi)[0], rtol=1e-12, atol=1e-12)


@pytest.mark.usefixtures('torch')
def test_losses_decrease(data):
    _, meta = train(data, dataclasses.replace(TINY, max_iterations=15))
    for net in ('net1', 'net2'):
        hist = np.array(meta['nets'][net]['runs'][0]['history'])
        assert np.all(np.diff(hist[:, 0]) <= 0) and hist[-1, 0] < hist[0, 0]


@pytest.mark.usefixtures('torch')
def test_save_load_round_trip(data, tmp_path, test_flights):
    model, meta = train(data, dataclasses.replace(TINY, residual=True))
    path = save_model(model, tmp_path / 'm.npz')
    assert path.with_suffix('.json').exists()
    back = load_model(path)
    assert (back.kind, back.with_time, back.observations) == ('dual', True, 10)
    assert back.metadata['sizes'] == meta['sizes']
    for na, nb in zip(model.nets, back.nets):
        assert na.sizes == nb.sizes and np.array_equal(na.skip, nb.skip)
    tr = test_flights[0]
    pa = AnnPredictor(model).predict(tr.t[:10], tr.p[:10])
    pb = AnnPredictor(back).predict(tr.t[:10], tr.p[:10])
    assert np.array_equal(pa.points, pb.points)
    assert np.array_equal(pa.strike.point, pb.strike.point)


@pytest.mark.usefixtures('torch')
def test_quadratic_model(train_csv, tmp_path, test_flights):
    deg = {'degrees_pre': (2, 2, 2), 'degrees_post': (2, 1, 2)}
    data = build_training_set(read_trajectories(train_csv), **deg)
    assert data.pre.shape[1] == 9 and data.post.shape[1] == 8
    with pytest.raises(ValueError, match='degrees'):
        train(data, TINY)
    model, meta = train(data, dataclasses.replace(TINY, loss='positions', **deg))
    assert meta['sizes'] == [[40, 4, 9], [9, 5, 8]]
    back = load_model(save_model(model, tmp_path / 'q.npz'))
    assert back.degrees_pre == (2, 2, 2) and back.degrees_post == (2, 1, 2)
    tr = test_flights[0]
    out = AnnPredictor(back).predict(tr.t[:10], tr.p[:10])
    assert out.strike is not None and out.strike.point[0] == pytest.approx(0.4)
    assert out.bounce is not None and out.bounce.point[2] == pytest.approx(0.02)


@pytest.mark.usefixtures('torch')
def test_train_and_save(train_csv, tmp_path):
    seen = []
    meta = train_and_save(train_csv, tmp_path / 'cli.npz', seed=5,
                          config=dataclasses.replace(TINY, kind='single'),
                          progress=seen.append, validation_csv=train_csv)
    assert meta['config']['seed'] == 5 and meta['kind'] == 'single'
    ev = meta['evaluation']          # the validation hook: figures and the file they are on
    assert ev['observations'] == 10 and ev['n'] + ev['skipped'] == 40
    assert ev['validation_data']['generator']['seed'] == 1003 and ev['mean_error_mm'] > 0
    assert meta['data']['file'] == 'train.csv' and meta['data']['generator']['seed'] == 1003
    assert seen and seen[-1].net == 'net'
    model = load_model(tmp_path / 'cli.npz')
    assert model.kind == 'single' and model.metadata['data']['trajectories'] == 40
    assert model.metadata['evaluation']['n'] == ev['n']


@pytest.mark.parametrize('name', sorted(ANN_PREDICTORS))
def test_shipped_models_load_and_predict(name, test_flights):
    pred = ANN_PREDICTORS[name]()
    assert isinstance(pred, Predictor) and pred.name == name
    for model in pred.models:
        meta = model.metadata
        for key in ('inputs', 'sizes', 'n_trajectories', 'training_time_s', 'data', 'config',
                    'evaluation'):
            assert key in meta, key
    tr = test_flights[1]
    out = pred.predict(tr.t[:10], tr.p[:10])
    assert out.predictor == name and out.observations_used == 10
    assert out.strike is not None and out.strike.point[0] == pytest.approx(0.4)
    assert out.t_ref == tr.t[9]


def test_prediction_near_truth(test_flights):
    """The shipped dual-ANN predicts a bounce and a strike near a simulated flight's own."""
    pred = ANN_PREDICTORS['dual_ann']()
    strike_err, bounce_err, consistent = [], [], []
    for tr in test_flights:
        ref = find_reference(tr, 0.4)
        if ref is None or ref.bounce_index < 10:
            continue
        out = pred.predict(tr.t, tr.p)          # all samples given: the first 10 are used
        assert out.bounce is not None and out.strike is not None
        assert out.bounce.point[2] == pytest.approx(0.02) and out.bounce.velocity[2] < 0
        assert out.strike.point[0] == pytest.approx(0.4) and out.strike.velocity[0] < 0
        assert out.sample_times.size == 0 or out.sample_times[0] > tr.t[-1]
        # the two nets are not tied to each other: a bounce predicted near the plane can
        # come after the strike, rarely
        consistent.append(tr.t[9] < out.bounce.t < out.strike.t
                          and 0.2 < out.bounce.point[0] < 1.3 and out.strike.point[2] > 0.02)
        strike_err.append(np.linalg.norm(out.strike.point - ref.strike_point))
        bounce_err.append(np.linalg.norm(out.bounce.point[:2] - ref.bounce_point[:2]))
        assert abs(out.strike.t - ref.strike_t) < 0.1
    assert len(strike_err) >= 15 and np.mean(consistent) >= 0.8
    assert np.median(strike_err) < 0.12 and np.median(bounce_err) < 0.2


def test_sampled_points(test_flights):
    pred = ANN_PREDICTORS['dual_ann']()
    tr = test_flights[2]
    out = pred.predict(tr.t[:10], tr.p[:10])
    c1, c2 = pred.coefficients(tr.t[:10], tr.p[:10])
    t0 = tr.t[0]
    assert out.sample_times[0] > tr.t[9] and out.sample_times[-1] == pytest.approx(out.strike.t)
    assert np.all(np.diff(out.sample_times) > 0)
    before = out.sample_times < out.bounce.t
    ts = out.sample_times - t0
    assert np.allclose(out.points[before], poly_position_descending(c1, ts[before]))
    assert np.allclose(out.points[~before], poly_position_descending(c2, ts[~before]))
    assert out.points.shape == out.velocities.shape == (len(out.sample_times), 3)
    assert out.strike.t - t0 == pytest.approx(strike_time(c2, 0.4))
    # another strike plane moves the strike along the post-bounce polynomials
    near = pred.predict(tr.t[:10], tr.p[:10], strike_x=0.2)
    assert near.strike.point[0] == pytest.approx(0.2) and near.strike.t > out.strike.t


def test_multi_model_prediction_near_truth(test_flights):
    """From 30 observations on, dual_ann_multi uses its K = 30 model, and it is closer."""
    pred = ANN_PREDICTORS['dual_ann_multi']()
    assert [m.observations for m in pred.models] == [10, 20, 30]
    errs = []
    for tr in test_flights:
        ref = find_reference(tr, 0.4)
        if ref is None or ref.bounce_index < 30:
            continue
        assert pred.predict(tr.t[:19], tr.p[:19]).observations_used == 10
        assert pred.predict(tr.t[:29], tr.p[:29]).observations_used == 20
        out = pred.predict(tr.t[:30], tr.p[:30])
        assert out.observations_used == 30 and out.t_ref == tr.t[29]
        assert out.bounce is not None and out.strike is not None
        errs.append(np.hypot(*(out.strike.point - ref.strike_point)[1:]))
    assert len(errs) >= 15 and np.median(errs) < 0.05
