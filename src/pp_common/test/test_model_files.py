"""Model files: arrays and metadata round trip, and clear errors."""

import json

import numpy as np
import pytest

from pp_common.jsonio import plain as jsonable
from pp_common.model_files import open_model_file, save_model_file


def test_round_trip_with_the_metadata_beside(tmp_path):
    arrays = {'w': np.arange(6.0).reshape(2, 3), 'b': np.zeros(2)}
    path = save_model_file(tmp_path / 'm.npz', arrays, {'seed': np.int64(3), 'x': (1, 2)},
                           'fmt/1')
    assert json.loads((tmp_path / 'm.json').read_text()) == {'seed': 3, 'x': [1, 2],
                                                             'format': 'fmt/1'}
    with open_model_file(path, 'fmt/1') as (data, meta):
        assert np.array_equal(data['w'], arrays['w']) and meta['seed'] == 3


def test_bad_files_are_value_errors_naming_the_file(tmp_path):
    path = save_model_file(tmp_path / 'm.npz', {'w': np.ones(2)}, {}, 'fmt/1')
    with pytest.raises(ValueError, match=r"m.npz: format 'fmt/1' is not 'fmt/2'"):
        with open_model_file(path, 'fmt/2'):
            pass
    with pytest.raises(ValueError, match=r"m.npz: model file lacks the field 'nope"):
        with open_model_file(path, 'fmt/1') as (data, _):
            data['nope']
    with pytest.raises(ValueError, match='cannot read the model file'):
        with open_model_file(tmp_path / 'absent.npz', 'fmt/1'):
            pass
    with pytest.raises(ValueError, match='ends in .npz'):
        save_model_file(tmp_path / 'm.txt', {}, {}, 'fmt/1')
    assert jsonable({'a': np.float32(0.5), 'b': [np.bool_(True)]}) == {'a': 0.5, 'b': [True]}


def test_a_json_model_round_trips_strict_and_a_bad_file_names_itself(tmp_path):
    from pp_common.model_files import read_json_model, save_json_model
    path = save_json_model(tmp_path / 'sub' / 'm.json', {'e': 0.9, 'bad': float('nan')})
    assert read_json_model(path, 'a rebound model') == {'e': 0.9, 'bad': None}
    (tmp_path / 'broken.json').write_text('{"e": ')
    with pytest.raises(ValueError, match=r'broken.json: cannot read a rebound model'):
        read_json_model(tmp_path / 'broken.json', 'a rebound model')
