"""The seeds of every data set: disjoint roles, no test seed trained on, the shipped models'
records agree."""

import ast
import json
import sys
from pathlib import Path

import pytest

from pp_common import seeds
from pp_common.config import find_config_file

ROLES = ('train', 'validation', 'test')


def all_seeds(role):
    return {s for family in seeds.FAMILIES.values() for s in family[role]}


@pytest.mark.parametrize('name', sorted(seeds.FAMILIES))
def test_train_validation_and_test_seeds_of_a_family_are_disjoint(name):
    family = seeds.FAMILIES[name]
    assert tuple(family) == ROLES
    assert family['test'], f'{name}: a family without a test seed scores nothing'
    for role in ROLES:
        assert all(isinstance(s, int) and s >= 0 for s in family[role]), (name, role)
        assert len(set(family[role])) == len(family[role]), (name, role)
    train, val, test = (set(family[r]) for r in ROLES)
    assert not train & val and not train & test and not val & test, name


def test_no_test_seed_is_used_for_training_anywhere():
    assert not all_seeds('test') & all_seeds('train')


def test_no_validation_seed_of_a_family_is_another_familys_test_seed():
    assert not all_seeds('validation') & all_seeds('test')


def test_the_predictors_seed_ranges():
    predict = seeds.FAMILIES['predict']
    assert all(s in seeds.PREDICT_TRAIN_SEEDS for s in predict['train'])
    assert all(s >= seeds.PREDICT_TEST_FIRST for s in predict['test'])
    assert not any(s in seeds.PREDICT_TRAIN_SEEDS for s in predict['test'])
    assert seeds.PREDICT_TRAIN_SEEDS.stop <= seeds.PREDICT_TEST_FIRST
    # the validation seed lies in the training range: `pp train` refuses it by name
    assert seeds.PREDICT_VALIDATION in seeds.PREDICT_TRAIN_SEEDS
    assert seeds.RACKET_SEEDS == (seeds.RACKET_TRAIN, seeds.RACKET_VALIDATION,
                                  seeds.RACKET_TEST)


def test_every_named_seed_has_a_role():
    """A seed constant must be in FAMILIES (ranges and the offset are not seeds)."""
    not_seeds = {'PREDICT_TRAIN_SEEDS', 'PREDICT_TEST_FIRST', 'RACKET_SEEDS',
                 'RACKET_DISTILL_SEEDS', 'VISION_SEARCH_CALIBRATION_OFFSET', 'VISION_TUNING'}
    used = {s for role in ROLES for s in all_seeds(role)}
    for name, value in vars(seeds).items():
        if name.isupper() and name not in not_seeds and name != 'FAMILIES':
            assert isinstance(value, int) and value in used, name
    assert set(seeds.VISION_TUNING) <= used


def test_the_module_imports_only_the_standard_library():
    tree = ast.parse(Path(seeds.__file__).read_text())
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert names and all(n.split('.')[0] in sys.stdlib_module_names for n in names), names


def _json(name):
    return json.loads(find_config_file(f'models/{name}.json').read_text())


def test_the_shipped_models_record_these_seeds():
    assert _json('paper002_rebound')['source']['seed'] == seeds.REBOUND_FIT
    assert _json('physics_uncertainty')['source']['seed'] == seeds.UNCERTAINTY_FIT
    for name in ('dual_ann', 'single_ann', 'dual_ann_tuned', 'dual_ann_k20', 'dual_ann_k30'):
        meta = _json(name)['metadata']
        assert meta['data']['generator']['seed'] == seeds.PREDICT_TRAIN, name
        assert meta['evaluation']['validation_data']['generator']['seed'] == \
            seeds.PREDICT_VALIDATION, name
    distilled = _json('cascade_distilled')
    assert distilled['seeds'] == {'train': seeds.RACKET_DISTILL_TRAIN,
                                  'hard': seeds.RACKET_DISTILL_HARD,
                                  'validation': seeds.RACKET_DISTILL_VALIDATION,
                                  'test': seeds.RACKET_BENCH}
    for name in ('cascade_paper', 'cascade_free', 'cascade_spin', 'lwr', 'lwr_free'):
        data = _json(name)['data']
        got = tuple(d['seed'] if isinstance(d, dict) else d
                    for d in (data['train'], data['validation'], data['test_seed']))
        assert got == seeds.RACKET_SEEDS, name
