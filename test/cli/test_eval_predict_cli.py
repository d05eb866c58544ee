"""`pp eval-predict`: the JSON contract, both protocols, and bad arguments refused early."""

import json
import math
import os
import subprocess
import sys

import pytest

from pp_bringup import cli
from pp_bench.predict import eval_document
from pp_common.jsonio import plain as json_safe
from pp_common.trajectory_io import read_trajectories, write_trajectories

#: the keys every predictor's figures carry (the command-line contract)
KEYS = ('n', 'skipped', 'failed_predictions', 'mean_error_mm', 'sd_error_mm',
        'median_error_mm', 'p95_error_mm', 'max_error_mm', 'share_over_500mm',
        'success_rate', 'covariance_coverage_95', 'p99_latency_ms')
PREDICTORS = ('physics/paper000', 'physics/ekf', 'dual_ann')


@pytest.fixture(scope='module')
def sim_csv(tmp_path_factory):
    """Six simulated flights (a test seed), written once for the module."""
    from pp_sim.dataset import GeneratorConfig, generate
    path = tmp_path_factory.mktemp('eval') / 'sim.csv'
    generate(GeneratorConfig(n=6, seed=2001), path)
    return path


def strict_json(path):
    """The document at `path`; fails on NaN or Infinity (not JSON)."""
    def refuse(name):
        raise AssertionError(f'{path}: {name} is not JSON')
    return json.loads(path.read_text(), parse_constant=refuse)


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'pp_bringup.cli', 'eval-predict', *args],
                          capture_output=True, text=True, timeout=120, env=dict(os.environ))


@pytest.mark.parametrize('protocol', [['--observations', '10'], ['--lead-time', '0.15']])
def test_the_json_has_the_contract_keys_under_both_protocols(sim_csv, tmp_path, protocol):
    out = tmp_path / 'eval.json'
    args = [str(sim_csv)]
    for name in PREDICTORS:
        args += ['--predictor', name]
    res = run_cli(*args, '--strike-x', '0.4', *protocol, '--json', str(out))
    assert res.returncode == 0, res.stderr[-2000:]
    doc = strict_json(out)
    assert set(doc['predictors']) == set(PREDICTORS)
    for name, row in doc['predictors'].items():
        assert all(k in row for k in KEYS), (name, sorted(set(KEYS) - set(row)))
        assert row['n'] + row['skipped'] == 6
        assert row['n'] > 0 and row['p99_latency_ms'] > 0.0
        assert 0.0 <= row['success_rate'] <= 1.0
    assert doc['predictors']['dual_ann']['covariance_coverage_95'] is None
    if protocol[0] == '--lead-time':
        assert doc['protocol'] == {'lead_time_s': 0.15}
        # lead time 150 ms sees most of a flight: more than 10 observations on average
        assert doc['predictors']['physics/ekf']['mean_observations_used'] > 10
    else:
        assert doc['protocol'] == {'observations': 10}
    assert doc['input']['trajectories'] == 6 and doc['input']['duplicate_stamps'] == {}
    assert '| physics/ekf |' in res.stdout and 'p95 [mm]' in res.stdout


def test_infinite_and_undefined_figures_are_written_as_null():
    doc = eval_document({'a': {'mean_error_mm': math.nan, 'max_error_mm': math.inf,
                               'n': 0, 'covariance_coverage_95': None}},
                        'f.csv', 0.4, 10, None)
    text = json.dumps(doc, allow_nan=False)
    assert json.loads(text)['predictors']['a'] == {'mean_error_mm': None, 'max_error_mm': None,
                                                   'n': 0, 'covariance_coverage_95': None}
    assert json_safe([1.0, -math.inf, (2.0,)]) == [1.0, None, [2.0]]


def test_duplicate_stamps_are_reported_and_scored(sim_csv, tmp_path):
    trajs = read_trajectories(sim_csv)
    trajs[1].t[5] = trajs[1].t[4]
    path = tmp_path / 'dup.csv'
    write_trajectories(path, trajs)
    out = tmp_path / 'dup.json'
    res = run_cli(str(path), '--predictor', 'physics/paper000', '--json', str(out))
    assert res.returncode == 0, res.stderr[-2000:]
    assert f'duplicate stamps in trajectories {trajs[1].traj_id}' in res.stderr
    doc = strict_json(out)
    assert doc['input']['duplicate_stamps'] == {
        str(trajs[1].traj_id): {'count': 1, 'first_sample': 5, 'first_t': trajs[1].t[5]}}
    row = doc['predictors']['physics/paper000']
    assert row['n'] + row['skipped'] == 6


def bad_files(tmp_path, sim_csv):
    (tmp_path / 'empty.csv').write_text('')
    (tmp_path / 'header.csv').write_text('traj_id,t,x,y,z\n')
    (tmp_path / 'binary.csv').write_bytes(bytes(range(256)) * 4)
    (tmp_path / 'latin1.csv').write_bytes('traj_id,t,x,y,z\n0,0.1,1,2,\xe9\n'.encode('latin-1'))
    (tmp_path / 'header_bad.csv').write_text('id,t,x,y,z\n0,0,1,2,3\n')
    (tmp_path / 'number_bad.csv').write_text('traj_id,t,x,y,z\n0,0.0,1,2,3\n0,0.01,1,zz,3\n')
    (tmp_path / 'backwards.csv').write_text('traj_id,t,x,y,z\n7,0.02,1,2,3\n7,0.01,1,2,3\n')
    (tmp_path / 'folder.csv').mkdir()
    return {
        'missing': ([str(tmp_path / 'nope.csv')], 'no such file'),
        'empty': ([str(tmp_path / 'empty.csv')], 'empty file'),
        'header only': ([str(tmp_path / 'header.csv')], 'no trajectories'),
        'binary': ([str(tmp_path / 'binary.csv')], 'binary file'),
        'not utf-8': ([str(tmp_path / 'latin1.csv')], 'not a text file'),
        'bad header': ([str(tmp_path / 'header_bad.csv')], 'header must start'),
        'bad number': ([str(tmp_path / 'number_bad.csv')], "line 3: y 'zz' is not a number"),
        'backwards': ([str(tmp_path / 'backwards.csv')], 'backwards in trajectory 7'),
        'folder': ([str(tmp_path / 'folder.csv')], 'not a file'),
        'unknown predictor': ([str(sim_csv), '--predictor', 'physics/nope'],
                              "unknown predictor 'physics/nope'"),
        'predictor and all': ([str(sim_csv), '--predictor', 'physics/ekf', '--all'],
                              'mutually exclusive'),
        'observations 2': ([str(sim_csv), '--observations', '2'], '--observations must be >= 3'),
        'observations text': ([str(sim_csv), '--observations', 'ten'], 'invalid int value'),
        'lead time 0': ([str(sim_csv), '--lead-time', '0'], '--lead-time must be > 0'),
        'lead time negative': ([str(sim_csv), '--lead-time', '-0.1'], '--lead-time must be > 0'),
        'lead time nan': ([str(sim_csv), '--lead-time', 'nan'], '--lead-time must be > 0'),
        'both protocols': ([str(sim_csv), '--observations', '10', '--lead-time', '0.1'],
                           'mutually exclusive'),
        'strike x inf': ([str(sim_csv), '--strike-x', 'inf'], 'strike_x must be finite'),
        'json folder missing': ([str(sim_csv), '--json', str(tmp_path / 'no' / 'x.json')],
                                'does not exist'),
        'json is a folder': ([str(sim_csv), '--json', str(tmp_path)], 'is a directory'),
        'no file': ([], 'the following arguments are required: file'),
    }


def test_bad_arguments_exit_2_with_one_line(sim_csv, tmp_path, capsys):
    for case, (args, match) in bad_files(tmp_path, sim_csv).items():
        try:
            rc = cli.main(['eval-predict', *args])
        except SystemExit as exc:     # argparse's usage errors
            rc = exc.code
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2, case
        assert len(err) == 1 and match in err[0], (case, err)
        assert err[0].startswith('pp'), (case, err)


def test_a_bad_argument_leaves_no_traceback_and_no_output(tmp_path):
    out = tmp_path / 'x.json'
    res = run_cli(str(tmp_path / 'nope.csv'), '--all', '--json', str(out))
    assert res.returncode == 2 and res.stdout == ''
    assert res.stderr.strip() == f'pp: error: {tmp_path / "nope.csv"}: no such file'
    assert not out.exists()
    res = run_cli(str(tmp_path / 'nope.csv'), '--lead-time', '0')
    assert res.returncode == 2 and 'Traceback' not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_a_run_where_every_prediction_fails_ends_in_one_line_with_exit_1(sim_csv, tmp_path):
    # equal stamps: every flight merges into one observation, every predictor refuses it
    trajs = read_trajectories(sim_csv)
    for tr in trajs:
        tr.t[:] = tr.t[0]
    path = tmp_path / 'equal.csv'
    write_trajectories(path, trajs)
    out = tmp_path / 'equal.json'
    res = run_cli(str(path), '--predictor', 'physics/ekf', '--json', str(out))
    assert res.returncode == 1 and 'Traceback' not in res.stderr
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and 'every prediction failed' in err[0], err
    assert 'need at least 3' in err[0] and 'duplicate stamps in trajectories' in err[0]
    row = strict_json(out)['predictors']['physics/ekf']    # the figures are still written
    assert row['n'] > 0 and row['failed_predictions'] == row['n']


def test_observations_below_a_predictors_minimum_are_refused_before_the_run(sim_csv):
    res = run_cli(str(sim_csv), '--predictor', 'dual_ann', '--observations', '5')
    assert res.returncode == 2 and res.stdout == ''
    assert res.stderr.strip() == ('pp: error: --observations 5: dual_ann needs at least 10 '
                                  '(choose the predictors with --predictor)')
