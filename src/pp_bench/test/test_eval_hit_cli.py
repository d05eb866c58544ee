"""`pp eval-predict --hit-box`: the hit-volume protocol's arguments, table and JSON."""

import json

import numpy as np
import pytest

from pp_bench.predict import check_hit_arguments, parse_hit_box
from pp_bringup import cli
from pp_common.trajectory_io import ObservedTrajectory, write_trajectories
from pp_physics.hit import DEFAULT_POLICY, HitBox

PREDICTOR = 'physics/paper000'
#: the keys the hit-volume protocol adds to each predictor's figures
HIT_KEYS = ('hit_rate', 'false_hit_rate', 'hits', 'n_never_enters', 'false_hits',
            'hit_box', 'hit_policy', 'mean_lead_s', 'hit_time_error_ms')
#: keys of the plane protocol's figures, there too
PLANE_KEYS = ('n', 'skipped', 'failed_predictions', 'mean_error_mm', 'median_error_mm',
              'p95_error_mm', 'share_over_500mm', 'success_rate', 'covariance_coverage_95',
              'p99_latency_ms', 'strike_time_error_ms', 'mean_observations_used')


def ballistic(traj_id, y0=0.0, vy=0.0, v_up=2.7, dt=1 / 180):
    """A flight from x = 2.6 m at -4 m/s bouncing at 0.35 s (x = 1.2 m), 180 Hz."""
    t = np.arange(int(0.85 / dt)) * dt
    tau = t - 0.35
    z = np.where(tau <= 0, 0.02 - 3.0 * tau - 4.905 * tau ** 2,
                 0.02 + v_up * tau - 4.905 * tau ** 2)
    return ObservedTrajectory(traj_id, t, np.column_stack([2.6 - 4.0 * t, y0 + vy * t, z]))


@pytest.fixture(scope='module')
def hit_csv(tmp_path_factory):
    """Four flights into the box and one leaving sideways past |y| = 0.9 m."""
    path = tmp_path_factory.mktemp('hit') / 'hit.csv'
    trajs = [ballistic(i, y0=0.05 * i, v_up=2.5 + 0.1 * i) for i in range(4)]
    trajs.append(ballistic(4, y0=-0.6, vy=3.5))
    write_trajectories(path, trajs)
    return path


def run(capsys, *args):
    try:
        rc = cli.main(['eval-predict', *map(str, args)])
    except SystemExit as exc:       # argparse's usage errors
        rc = exc.code
    out = capsys.readouterr()
    return rc, out.out, out.err.strip().splitlines()


@pytest.mark.parametrize('args, match', [
    (['--hit-box', '0,1,0'], 'four numbers'),
    (['--hit-box', '0,1,0,1,2'], 'four numbers'),
    (['--hit-box', 'a,b,c,d'], 'four numbers'),
    (['--hit-box', ''], 'four numbers'),
    (['--hit-box', '1,0,0,0.8'], 'XMIN < XMAX'),
    (['--hit-box', '0,1,0.8,0.8'], 'ZMIN < ZMAX'),
    (['--hit-box', 'nan,1,0,0.8'], 'finite'),
    (['--hit-box', '0,inf,0,0.8'], 'finite'),
    (['--hit-policy', 'apex'], '--hit-policy needs --hit-box'),
    (['--hit-box', 'default', '--hit-policy', 'lob'], "hit policy 'lob' is not one of"),
    (['--hit-box', 'default', '--strike-x', '0.4'], 'mutually exclusive'),
    (['--hit-box', 'default', '--observations', '10', '--lead-time', '0.1'],
     'mutually exclusive'),
])
def test_bad_hit_arguments_exit_2_with_one_line(hit_csv, capsys, args, match):
    rc, out, err = run(capsys, hit_csv, '--predictor', PREDICTOR, *args)
    assert rc == 2 and out == ''
    assert len(err) == 1 and match in err[0] and err[0].startswith('pp'), err
    assert 'Traceback' not in err[0]


def test_the_hit_box_values():
    assert parse_hit_box('default') == HitBox((-0.18, 0.78), (-0.88, 0.88), (0.02, 0.78))
    assert parse_hit_box(' DEFAULT ') == HitBox()
    assert parse_hit_box('-0.1,0.5,0.05,0.6') == HitBox((-0.1, 0.5), HitBox().y_range, (0.05, 0.6))
    assert check_hit_arguments(None, None) == (None, None)
    box, policy = check_hit_arguments('default', None)
    assert box == HitBox() and policy.name == DEFAULT_POLICY


def test_a_hit_box_run_writes_the_new_keys(hit_csv, tmp_path, capsys):
    out = tmp_path / 'hit.json'
    rc, table, err = run(capsys, hit_csv, '--predictor', PREDICTOR, '--hit-box=-0.2,0.8,0,0.8',
                         '--hit-policy', 'apex', '--observations', '10', '--json', out)
    assert rc == 0, err
    doc = json.loads(out.read_text())
    assert doc['hit_box'] == [-0.2, 0.8, -0.88, 0.88, 0.0, 0.8] and doc['hit_policy'] == 'apex'
    assert doc['strike_x'] is None and doc['protocol'] == {'observations': 10}
    assert {'file', 'input', 'figures', 'predictors'} <= set(doc)
    row = doc['predictors'][PREDICTOR]
    assert all(k in row for k in HIT_KEYS + PLANE_KEYS), sorted(
        set(HIT_KEYS + PLANE_KEYS) - set(row))
    assert row['n'] == 4 and row['n_never_enters'] == 1 and row['skipped'] == 0
    assert 0.0 <= row['hit_rate'] <= 1.0 and 0.0 <= row['false_hit_rate'] <= 1.0
    assert 'policy apex' in table and 'hit box x [-0.2, 0.8] y [-0.88, 0.88] z [0, 0.8] m' in table
    assert '| hit rate | false hits |' in table


def test_the_default_box_and_policy_under_the_lead_time(hit_csv, capsys, tmp_path):
    out = tmp_path / 'lead.json'
    rc, table, err = run(capsys, hit_csv, '--predictor', PREDICTOR, '--hit-box', 'default',
                         '--lead-time', '0.15', '--json', out)
    assert rc == 0, err
    doc = json.loads(out.read_text())
    assert doc['hit_policy'] == DEFAULT_POLICY and doc['protocol'] == {'lead_time_s': 0.15}
    row = doc['predictors'][PREDICTOR]
    assert row['n'] == 4 and row['mean_lead_s'] >= 0.15
    assert f'policy {DEFAULT_POLICY}' in table and 'lead time 150 ms' in table


def test_the_plane_protocol_is_unchanged(hit_csv, capsys, tmp_path):
    out = tmp_path / 'plane.json'
    rc, table, err = run(capsys, hit_csv, '--predictor', PREDICTOR, '--json', out)
    assert rc == 0, err
    doc = json.loads(out.read_text())
    assert doc['strike_x'] == 0.4 and 'hit_box' not in doc and 'hit_policy' not in doc
    assert 'hit_rate' not in doc['predictors'][PREDICTOR]
    assert 'strike plane x = 0.4 m' in table and 'hit rate' not in table


def test_nothing_scored_under_the_hit_box_is_exit_1(tmp_path, capsys):
    path = tmp_path / 'short.csv'       # every recording ends inside the box before the apex
    trajs = [ballistic(i, y0=0.05 * i) for i in range(3)]
    for tr in trajs:
        keep = tr.t <= 0.5
        tr.t, tr.p = tr.t[keep], tr.p[keep]
    write_trajectories(path, trajs)
    rc, _, err = run(capsys, path, '--predictor', PREDICTOR, '--hit-box', 'default',
                     '--hit-policy', 'apex')
    assert rc == 1 and len(err) == 1 and 'no flight could be scored of 3' in err[0], err
    assert 'no_reference 3' in err[0]
