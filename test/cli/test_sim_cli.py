"""`pp sim ...` on the command line: calibrate-real (tables, strict JSON, one-line errors;
the fit itself is tested on synthetic flights in src/pp_sim/test) and generate's argument
checks."""

import json
import os
import subprocess
import sys

from pp_sim.dataset import GeneratorConfig, generate


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'pp_bringup.cli', 'sim', 'calibrate-real',
                           *args], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ))


def strict_json(path):
    def refuse(name):
        raise AssertionError(f'{path}: {name} is not JSON')
    return json.loads(path.read_text(), parse_constant=refuse)


def test_calibrate_real_recovers_a_simulated_set(tmp_path):
    # simulated flights with the nominal coefficients (C_D 0.48) stand in for a real set
    data = tmp_path / 'flights.csv'
    generate(GeneratorConfig(n=12, seed=1700), data)
    out = tmp_path / 'cal.json'
    res = run_cli(str(data), '--strike-x', '0.4', '--json', str(out))
    assert res.returncode == 0, res.stderr
    assert 'C_D' in res.stdout
    doc = strict_json(out)
    assert doc['used'] >= 8
    text = json.dumps(doc)
    assert 'residual' in text


def test_calibrate_real_refuses_bad_input_in_one_line(tmp_path):
    for args, code, named in (([str(tmp_path / 'nope.csv')], 2, 'nope.csv'),
                              ([str(tmp_path / 'empty.csv')], 2, 'no flights'),
                              ([str(tmp_path / 'short.csv')], 1, 'no flight could be fitted'),
                              ([str(tmp_path / 'short.csv'), '--json',
                                str(tmp_path / 'no' / 'dir' / 'x.json')], 2, '--json')):
        (tmp_path / 'empty.csv').write_text('traj_id,t,x,y,z\n')
        (tmp_path / 'short.csv').write_text('traj_id,t,x,y,z\n0,0.0,2.7,0,0.3\n'
                                            '0,0.005,2.68,0,0.31\n0,0.01,2.66,0,0.32\n')
        res = run_cli(*args)
        assert res.returncode == code, (args, res.stderr)
        assert 'Traceback' not in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and named in res.stderr


def test_generate_refuses_bad_arguments_in_one_line(tmp_path):
    out = str(tmp_path / 'x.csv')
    for args, named in ((['--n', '0', '--seed', '1'], '--n'),
                        (['--n', '2', '--seed', '1', '--noise-along', '-1'], '--noise-along'),
                        (['--n', '2', '--seed', '1', '--fps', '0'], '--fps')):
        res = subprocess.run([sys.executable, '-m', 'pp_bringup.cli', 'sim', 'generate', *args,
                              '--out', out], capture_output=True, text=True, timeout=120,
                             env=dict(os.environ))
        assert res.returncode == 2, (args, res.stderr)
        assert 'Traceback' not in res.stderr and named in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / 'x.csv').exists()
