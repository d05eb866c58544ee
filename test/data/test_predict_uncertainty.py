"""The strike covariance of the polynomial physics predictors on simulated validation flights.

The flights come from the simulator (``pp_sim.dataset``, a validation seed), so these live
here rather than in pp_predict's own tests: the fit command end to end, and the coverage of
the 95 % ellipse on a small sample within a broad band.
"""

import subprocess
import sys

import pytest

from pp_common import seeds
from pp_common.trajectory_io import read_trajectories
from pp_predict.evaluate import evaluate
from pp_predict.physics import PHYSICS_PREDICTORS
from pp_predict.physics.uncertainty import load_uncertainty_model, PHASES

VALIDATION_SEED = seeds.UNCERTAINTY_VALIDATION   #: not the fit's, never a test seed
N_FLIGHTS = 60


@pytest.fixture(scope='module')
def validation_csv(tmp_path_factory):
    from pp_sim.dataset import GeneratorConfig, generate
    path = tmp_path_factory.mktemp('unc') / 'val.csv'
    generate(GeneratorConfig(n=N_FLIGHTS, seed=VALIDATION_SEED), path)
    return path


def fit_cli(*args):
    return subprocess.run([sys.executable, '-m', 'pp_predict.physics.uncertainty_fit', *args],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize('name', ['physics/paper000', 'physics/paper002', 'physics/paper003'])
@pytest.mark.parametrize('protocol', [{'observations': 10}, {'lead_time': 0.15}])
def test_shipped_model_covers_the_truth_about_95_percent_of_the_time(validation_csv, name,
                                                                     protocol):
    flights = read_trajectories(validation_csv)
    out = evaluate(PHYSICS_PREDICTORS[name](), flights, strike_x=0.4, **protocol)
    assert out['covariance_n'] >= 30
    assert 0.8 <= out['covariance_coverage_95'] <= 1.0, out['covariance_coverage_95']


def test_fit_command_writes_a_model_the_predictors_use(validation_csv, tmp_path):
    out = tmp_path / 'unc.json'
    res = fit_cli('--data', str(validation_csv), '--out', str(out),
                  '--predictor', 'physics/paper000')
    assert res.returncode == 0, res.stdout + res.stderr
    assert f'wrote {out}' in res.stdout
    model = load_uncertainty_model(out)
    assert model['source'] == {'file': 'val.csv', 'n': N_FLIGHTS, 'seed': VALIDATION_SEED,
                               'generator': 'pp sim generate'}
    entry = model['predictors']['physics/paper000']
    assert all(entry[phase]['n'] > 0 for phase in PHASES)
    # fitted on these flights, the ellipse holds about 95 % of them at 10 observations
    pred = PHYSICS_PREDICTORS['physics/paper000'](uncertainty_model=out)
    cov = evaluate(pred, read_trajectories(validation_csv), 10, 0.4)['covariance_coverage_95']
    assert 0.85 <= cov <= 1.0


def test_fit_command_refuses_a_missing_data_file_in_one_line(tmp_path):
    res = fit_cli('--data', str(tmp_path / 'none.csv'), '--out', str(tmp_path / 'm.json'))
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and 'none.csv' in res.stderr
    assert not (tmp_path / 'm.json').exists()
