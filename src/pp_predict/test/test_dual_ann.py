"""Tests of the ANN predictors' numpy inference (paper 000): polynomials, models, files.

No torch and no simulator here: the training tests and those on simulated flights are in
the root test/data/test_predict_ann.py. A shipped model file that is missing fails these tests.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pp_predict.ann.model import AnnModel, input_features, load_model, Mlp, save_model
from pp_predict.ann.poly import bounce_time, poly_position_descending, strike_time
from pp_predict.ann.predictor import (ANN_PREDICTORS, AnnPredictor, default_model_path,
                                      PREDICTOR_MODELS)
from pp_predict.ann.train_config import PRESETS, TrainConfig
from pp_predict.ann.training_set import build_training_set, fit_segment

HERE = Path(__file__).resolve()


def test_fit_segment_recovers_polynomials():
    t = np.linspace(0.0, 0.3, 20)
    c = np.array([-6.0, 3.0, 0.4, -0.2, -4.0, 1.5, 0.3])
    assert np.allclose(fit_segment(t, poly_position_descending(c, t)), c)


@pytest.mark.parametrize('degrees', [(1, 1, 2), (2, 2, 2), (2, 1, 2)])
def test_polynomials(degrees):
    rng = np.random.default_rng(1)
    c = rng.normal(size=sum(d + 1 for d in degrees))
    t = np.linspace(0.0, 0.4, 25)
    p = poly_position_descending(c, t, degrees)
    assert p.shape == (25, 3)
    assert np.allclose(fit_segment(t, p, degrees), c)
    assert np.allclose(poly_position_descending(c, 0.1, degrees), p[np.argmin(abs(t - 0.1))],
                       atol=0.2)


def test_event_roots():
    # x(t) = 3 - 6 t (+ 1.5 t^2: drag): reaches 0.4 moving toward -x
    lin = np.array([-6.0, 3.0, 0.0, 0.0, -4.9, 1.0, 0.3])
    assert strike_time(lin, 0.4) == pytest.approx(2.6 / 6.0)
    quad = np.array([1.5, -6.0, 3.0, 0.0, 0.0, -4.9, 1.0, 0.3])
    ts = strike_time(quad, 0.4, (2, 1, 2))
    assert 1.5 * ts ** 2 - 6.0 * ts + 3.0 == pytest.approx(0.4) and 3.0 * ts - 6.0 < 0
    assert strike_time(quad, -5.0, (2, 1, 2)) is None      # never gets there
    assert strike_time(-lin, 0.4) is None                   # moving away
    tb = bounce_time(lin)
    assert -4.9 * tb ** 2 + tb + 0.3 == pytest.approx(0.02) and -9.8 * tb + 1.0 < 0
    assert bounce_time(np.array([-6.0, 3.0, 0.0, 0.0, -4.9, 1.0, -0.3])) is None


def test_every_shipped_model_file_is_there():
    """A lost model file turns the tests red (the registry's predictors need them all)."""
    names = set(PRESETS) | {f for files in PREDICTOR_MODELS.values() for f in files}
    for name in sorted(names):
        path = default_model_path(name)        # ConfigNotFoundError names where it looked
        assert path.is_file(), f'{path}: shipped model missing'
        assert path.with_suffix('.json').is_file(), f'{path}: its .json is missing'


def test_presets_match_shipped_models():
    for name, cfg in PRESETS.items():
        meta = load_model(default_model_path(name)).metadata
        assert TrainConfig(**{k: tuple(v) if isinstance(v, list) else v
                              for k, v in meta['config'].items()}) == cfg, name


def test_reference_model_sizes():
    model = ANN_PREDICTORS['dual_ann']().model
    assert [n.sizes[1:] for n in model.nets] == [[10, 7], [20, 7]]
    assert model.n_inputs in (30, 40)
    single = ANN_PREDICTORS['single_ann']().model
    assert single.kind == 'single' and single.nets[0].sizes[1:] == [10, 6]


def test_model_choice_by_observations():
    a, b = _toy_model(), _toy_model(k=12)
    pred = AnnPredictor([b, a], 'toy')
    assert pred.min_observations == 10 and pred.model is a
    t, p = np.arange(14) * 0.006, np.zeros((14, 3))
    assert pred.predict(t[:11], p[:11]).observations_used == 10
    assert pred.predict(t[:12], p[:12]).observations_used == 12
    assert pred.predict(t, p).observations_used == 12
    with pytest.raises(ValueError, match='different'):
        AnnPredictor([a, a])
    with pytest.raises(ValueError, match='AnnModel'):
        AnnPredictor([])


def _toy_model(kind='dual', with_time=False, k=10) -> AnnModel:
    rng = np.random.default_rng(0)
    n_in = (3 if not with_time else 4) * k

    def net(a, h, b):
        return Mlp([rng.normal(size=(a, h)) * 0.1, rng.normal(size=(h, b)) * 0.1],
                   [np.zeros(h), np.zeros(b)], np.zeros(a), np.ones(a), np.zeros(b),
                   np.ones(b))
    nets = [net(n_in, 3, 7), net(7, 3, 7)] if kind == 'dual' else [net(n_in, 3, 6)]
    return AnnModel(kind, nets, k, with_time)


def test_input_features():
    t = np.arange(10) * 0.01 + 5.0
    p = np.arange(30.0).reshape(10, 3)
    f = input_features(t, p, 10, True).reshape(10, 4)
    assert np.allclose(f[:, :3], p) and np.allclose(f[:, 3], t - 5.0)
    assert np.array_equal(input_features(t, p, 10, False), p.reshape(-1))


@pytest.mark.parametrize('t, p, match', [
    (np.arange(9) * 0.006, np.ones((9, 3)), 'at least 10'),
    (np.arange(10) * 0.006, np.ones((10, 2)), 'must be'),
    (np.arange(10)[::-1] * 0.006, np.ones((10, 3)), 'increase'),
    (np.arange(10) * 0.006, np.full((10, 3), np.nan), 'finite'),
])
def test_bad_observations_raise(t, p, match):
    with pytest.raises(ValueError, match=match):
        AnnPredictor(_toy_model()).predict(t, p)


def test_bad_models_and_configs_raise(tmp_path):
    with pytest.raises(ValueError, match='kind'):
        AnnModel('triple', _toy_model().nets)
    with pytest.raises(ValueError, match='nets'):
        AnnModel('single', _toy_model().nets)
    with pytest.raises(ValueError, match='nets'):
        AnnModel('dual', _toy_model().nets, with_time=True)
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(b'not a model')
    with pytest.raises(ValueError, match='bad.npz'):
        load_model(bad)
    with pytest.raises(ValueError, match='npz'):
        save_model(_toy_model(), tmp_path / 'm.pkl')
    with pytest.raises(ValueError, match='optimizer'):
        TrainConfig(optimizer='sgd')
    with pytest.raises(ValueError, match='loss'):
        TrainConfig(loss='huber')
    with pytest.raises(ValueError, match='strike_x'):
        AnnPredictor(_toy_model()).predict(np.arange(10) * 0.006, np.ones((10, 3)),
                                           strike_x=float('nan'))
    with pytest.raises(ValueError, match='usable'):
        build_training_set([])


def test_single_model_strike_plane():
    pred = AnnPredictor(_toy_model('single'))
    t, p = np.arange(10) * 0.006, np.zeros((10, 3))
    out = pred.predict(t, p)
    assert out.bounce is None and out.strike.point[0] == pytest.approx(0.4)


def test_flake8():
    """The files of this module pass the project's linter (line length 99)."""
    if shutil.which('flake8') is None and subprocess.run(
            [sys.executable, '-m', 'flake8', '--version'], capture_output=True).returncode:
        pytest.skip('flake8 not installed')
    files = sorted((HERE.parents[1] / 'pp_predict' / 'ann').glob('*.py')) + [HERE]
    res = subprocess.run([sys.executable, '-m', 'flake8', '--max-line-length', '99',
                          *map(str, files)], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
