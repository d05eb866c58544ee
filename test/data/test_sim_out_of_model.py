"""`pp sim generate --truth out-of-model` and `pp bench predict`'s out-of-model set beside
the in-model one (JSON shape, ratio, side-by-side table)."""

import json

import pytest

from pp_bringup import cli
from pp_bench.predict import bench_predict, format_comparison
from pp_common.jsonio import write_json

PROTOCOL_KEYS = ('n', 'failed_predictions', 'mean_error_mm', 'p95_error_mm', 'success_rate',
                 'covariance_coverage_95')


def test_sim_generate_writes_the_out_of_model_layout(tmp_path, capsys):
    out = tmp_path / 'oom.csv'
    rc = cli.main(['sim', 'generate', '--truth', 'out-of-model', '--n', '3', '--seed', '5',
                   '--out', str(out), '--fps', '180'])
    assert rc == 0
    meta = json.loads((tmp_path / 'oom.meta.json').read_text())
    assert meta['truth'] == 'out-of-model' and len(meta['trajectories']) == 3
    assert meta['out_of_model']['observation']['fps'] == 180.0
    assert (tmp_path / 'oom.truth.npz').is_file()
    assert out.read_text().startswith('traj_id,t,x,y,z')
    assert 'wrote' in capsys.readouterr().out


def test_sim_generate_refuses_a_bad_truth_or_rate(tmp_path, capsys):
    base = ['sim', 'generate', '--n', '1', '--seed', '1', '--out', str(tmp_path / 'x.csv')]
    with pytest.raises(SystemExit) as exc:
        cli.main(base + ['--truth', 'other'])
    assert exc.value.code == 2
    assert cli.main(base + ['--fps', '0']) == 2
    assert '--fps must be > 0' in capsys.readouterr().err


def test_bench_predict_reports_both_sets_side_by_side(tmp_path):
    res = bench_predict(n_test=12, names=['physics/ekf'], observations=(30,),
                        lead_times=(0.15,), out_of_model_seed=2101, out_dir=tmp_path)
    oom = res['out_of_model']
    assert (res['test_seed'], oom['test_seed']) == (2001, 2101)
    assert res['n_test'] == oom['n_test'] == 12
    for doc in (res, oom):
        for group, key in (('by_observations', '30'), ('by_lead_time', '150')):
            row = doc[group][key]['physics/ekf']
            assert all(k in row for k in PROTOCOL_KEYS)
            assert row['n'] > 0
    ratio = oom['ratio_mean_error']['by_observations']['30']['physics/ekf']
    assert ratio == pytest.approx(oom['by_observations']['30']['physics/ekf']['mean_error_mm']
                                  / res['by_observations']['30']['physics/ekf']
                                  ['mean_error_mm'])
    # the protocol's reference, read from the observations, against the true crossing
    assert oom['reference_check']['n'] > 0 and oom['reference_check']['mean_mm'] < 10.0
    path = tmp_path / 'bench.json'
    write_json(path, {'predict': res})
    doc = json.loads(path.read_text())['predict']
    assert set(doc['out_of_model']['by_lead_time']) == {'150'}
    table = format_comparison(res, 'by_lead_time', '150')
    assert '| physics/ekf |' in table and 'out/in mean' in table and 'seed 2101' in table
