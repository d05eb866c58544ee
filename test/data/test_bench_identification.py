"""`pp bench identification` on a short session: the protocol runs end to end, keeps its
JSON shape (a contract), and the estimate moves toward the worn racket."""

import json
import math
import os
import subprocess
import sys

from pp_bench.identification import bench_identification, format_identification, ROWS

FIGURES = ('mean_error_mm', 'median_error_mm', 'success_40cm', 'returned_rate')


def test_a_short_session_against_the_worn_racket():
    res = bench_identification(n_balls=24, presets=('worn',), fit=False)
    worn = res['racket']['worn']
    for row in ROWS:
        assert set(worn[row]) >= {'balls_1_20', 'balls_21_24'}
        for block in ('balls_1_20', 'balls_21_24'):
            assert set(worn[row][block]) >= set(FIGURES)
            assert 0.0 <= worn[row][block]['success_40cm'] <= 1.0
    c = worn['coefficients']
    assert set(c['checkpoints']) == {'1', '5', '10', '20'}
    final = c['final']['coefficients']
    # 24 strikes move the estimate most of the way from nominal (0.78, 0.40) to worn
    assert abs(final['k_e'] - 0.702) < 0.03 and abs(final['k_v'] - 0.52) < 0.05, final
    assert c['final']['observations_used'] >= 15
    assert c['update_cost']['updates'] > 0
    # the oracle and the estimate land closer than the nominal racket on the same balls
    first = 'balls_1_20'
    assert worn['oracle'][first]['mean_error_mm'] < worn['off'][first]['mean_error_mm']
    text = format_identification(res)
    assert 'racket worn' in text and 'after ball' in text


def test_the_command_line_writes_its_json(tmp_path):
    out = tmp_path / 'ident.json'
    env = dict(os.environ)
    res = subprocess.run([sys.executable, '-m', 'pp_bringup.cli', 'bench', 'identification',
                          '--balls', '6', '--racket', 'nominal', '--no-fit-check', '--json',
                          str(out)],
                         capture_output=True, text=True, timeout=600, env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    data = json.loads(out.read_text())
    nominal = data['racket']['nominal']
    for row in ROWS:
        f = nominal[row]['balls_1_6']
        assert all(k in f for k in FIGURES)
        assert f['mean_error_mm'] is None or math.isfinite(f['mean_error_mm'])
    assert 'coefficients' in nominal and 'fit_check' not in data
    assert 'racket nominal' in res.stdout


def test_the_fit_check_on_the_real_set():
    """The return-flight fit on real flights leaving the table: most flights checked,
    its bias and scatter small (BENCHMARKS.md: -0.03 m/s, 0.01-0.02 m/s)."""
    import pytest

    from pp_bench.identification import fit_check
    from pp_bringup import data_sets
    from pp_common.trajectory_io import read_trajectories
    path = data_sets.real_set_path()
    if not path.exists():
        pytest.skip(f'the real set is not here ({path})')
    f = fit_check(read_trajectories(path))
    assert f['flights'] >= 30
    assert all(abs(b) < 0.1 for b in f['mean_error_m_s']), f
    assert all(s < 0.1 for s in f['sd_error_m_s']), f
