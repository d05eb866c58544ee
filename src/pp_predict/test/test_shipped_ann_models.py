"""The shipped ANN model files give the reference outputs to the bit.

``data/ann_reference.npz`` holds, for every shipped model (config/models/dual_ann*.npz,
single_ann.npz), the sha256 of its nets' parameters, its settings, and the nets' outputs on
16 inputs drawn around the first net's training mean (numpy seed 7); and, for every ANN
predictor, its strike and every fifth sampled point from 10, 20 and 30 observations of
three fixed ballistic flights at 169 Hz, computed from the models' v1 files (format
``pp-ann-model/1``); the shipped files, in the :mod:`pp_common.model_files` format, must
reproduce them exactly (``np.array_equal``, not a tolerance).
"""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from pp_predict.ann.model import load_model, MODEL_FORMAT
from pp_predict.ann.predictor import ANN_PREDICTORS, default_model_path

REFERENCE = Path(__file__).resolve().parent / 'data' / 'ann_reference.npz'
MODELS = ('dual_ann', 'dual_ann_tuned', 'dual_ann_k20', 'dual_ann_k30', 'single_ann')


@pytest.fixture(scope='module')
def reference():
    with np.load(REFERENCE, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _digest(net) -> str:
    h = hashlib.sha256()
    for a in net.weights + net.biases + [net.x_mean, net.x_scale, net.y_mean, net.y_scale]:
        h.update(np.ascontiguousarray(a, dtype='<f8').tobytes())
    if net.skip is not None:
        h.update(np.ascontiguousarray(net.skip, dtype='<f8').tobytes())
    return h.hexdigest()


@pytest.mark.parametrize('name', MODELS)
def test_shipped_model_loads_with_the_reference_weights_and_outputs(name, reference):
    model = load_model(default_model_path(name))
    assert model.metadata['config']['kind'] == model.kind
    settings = np.array([model.observations, float(model.with_time), model.strike_x,
                         model.bounce_z, *model.degrees_pre, *model.degrees_post,
                         model.rate_hz])
    assert np.array_equal(settings, reference[f'{name}_settings'])
    y = reference[f'{name}_x']
    for i, net in enumerate(model.nets):
        assert _digest(net) == str(reference[f'{name}_net{i}_sha256']), f'{name} net {i}'
        y = net(y)
        assert np.array_equal(y, reference[f'{name}_net{i}']), f'{name} net {i} outputs'
    assert f'{name}_net{len(model.nets)}' not in reference


@pytest.mark.parametrize('name', sorted(ANN_PREDICTORS))
def test_every_ann_predictor_gives_the_reference_predictions(name, reference):
    predictor = ANN_PREDICTORS[name]()
    t = reference['flight_t']
    for i, p in enumerate(reference['flight_p']):
        for k in (10, 20, 30):
            pred = predictor.predict(t[:k], p[:k], 0.4)
            key = f'pred_{name}_{i}_{k}'
            s = pred.strike
            assert s is not None, key
            assert np.array_equal(np.concatenate([[s.t], s.point, s.velocity]),
                                  reference[key + '_strike']), key
            assert np.array_equal(np.asarray(pred.points)[::5], reference[key + '_points']), key


def test_the_files_are_model_files_of_the_current_format():
    for name in MODELS:
        path = default_model_path(name)
        assert json.loads(path.with_suffix('.json').read_text())['format'] == MODEL_FORMAT
