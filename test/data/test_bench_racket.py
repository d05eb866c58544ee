"""`pp bench racket` on a few balls: the protocol runs end to end and keeps its JSON shape."""

import json
import math
import os
import subprocess
import sys

import pytest

from pp_bench.racket import (bench_racket, GRID6, GRID9, incoming_balls, SPIN_CLASSES,
                             VARIANTS)

KEYS = ('n', 'mean_error_mm', 'sd_error_mm', 'p95_error_mm', 'success_40cm', 'success_30cm',
        'success_20cm', 'worst_target_success_40cm', 'p50_plan_ms', 'p99_plan_ms',
        'parameters')


def test_target_layouts_lie_on_the_opponents_half():
    for layout in (GRID9, GRID6):
        for x, y in layout:
            assert 1.37 < x < 2.74 and abs(y) < 0.7625
    assert len(GRID9) == 9 and len(set(GRID9)) == 9 and len(GRID6) == 6


def test_incoming_balls_cross_the_hit_plane_in_every_spin_class():
    balls = incoming_balls(2, seed=11)
    assert [b.spin_class for b in balls] == [c for c in SPIN_CLASSES for _ in range(2)]
    for b in balls:
        assert abs(b.p[0] - 0.4) < 1e-3 and b.v[0] < 0.0 and -30.0 < b.a_z < 0.0
        assert b.trajectory.t[0] <= b.t_hit <= b.trajectory.t[-1]


def test_the_physics_planner_returns_balls_on_the_true_feed():
    res = bench_racket(balls_per_target=4, layout='grid6', names=['physics_free'],
                       feeds=['true', 'true_nominal_racket'], ablation=False)
    for feed in ('true', 'true_nominal_racket'):
        r = res['by_feed'][feed]['physics_free']
        assert r['n'] == 24 and all(k in r for k in KEYS)
        assert r['returned_rate'] >= 0.9 and r['success_40cm'] >= 0.8
        for k in ('success_40cm', 'success_30cm', 'success_20cm', 'returned_rate'):
            assert 0.0 <= r[k] <= 1.0
        assert r['success_20cm'] <= r['success_30cm'] <= r['success_40cm']
    # the racket the planner assumes lands the ball nearer than the per-ball racket
    assert (res['by_feed']['true_nominal_racket']['physics_free']['mean_error_mm']
            < res['by_feed']['true']['physics_free']['mean_error_mm'])
    # the calibrated simulator's balls spread their drag (C_D 0.29-0.55) around the 0.48 the
    # planner assumes: about 45 mm on the distilled cascade's validation rows
    assert res['by_feed']['true_nominal_racket']['physics_free']['mean_error_mm'] < 70.0
    # the planned returns' apex, under the planner's limit
    from pp_racket.base import MAX_APEX_HEIGHT
    apex = res['by_feed']['true']['physics_free']['apex_height_m']
    assert 0.0 < apex['p50'] <= apex['p95'] <= MAX_APEX_HEIGHT


def test_the_predicted_feed_plans_with_the_predictors_spin_beside_the_estimate():
    feeds = ['predicted', 'predicted_spin_estimate']
    res = bench_racket(balls_per_target=4, layout='grid6', names=['physics_free'],
                       feeds=feeds, ablation=False)
    own, est = (res['by_feed'][f]['physics_free'] for f in feeds)
    assert all(k in own for k in KEYS) and all(k in est for k in KEYS)
    # physics/ekf gives its spin at every strike it predicts: the auto source takes it;
    # the other feed (same balls, observations and rackets) always the estimate
    assert own['spin_used']['prediction'] > 0 and own['spin_used']['estimate'] == 0
    assert est['spin_used']['prediction'] == 0 and est['spin_used']['estimate'] > 0
    assert sum(own['spin_used'].values()) == sum(est['spin_used'].values()) <= 24
    assert own['mean_error_mm'] != est['mean_error_mm']
    assert 'spin_used' not in bench_racket(balls_per_target=4, layout='grid6',
                                           names=['physics_free'], feeds=['true'],
                                           ablation=False)['by_feed']['true']['physics_free']


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match='unknown planner'):
        bench_racket(balls_per_target=4, names=['nope'])
    with pytest.raises(ValueError, match='layout'):
        bench_racket(balls_per_target=4, layout='grid7')
    with pytest.raises(ValueError, match='balls per target'):
        bench_racket(balls_per_target=2)
    assert set(VARIANTS) >= {'physics', 'physics_free', 'cascade', 'cascade_paper', 'lwr'}


def test_the_command_line_writes_the_contract_shape(tmp_path):
    out = tmp_path / 'racket.json'
    res = subprocess.run([sys.executable, '-m', 'pp_bringup.cli', 'bench', 'racket',
                          '--planner', 'physics_free', '--balls-per-target', '4', '--layout',
                          'grid6', '--no-ablation', '--json', str(out)],
                         capture_output=True, text=True,
                         timeout=300, env=dict(os.environ))
    assert res.returncode == 0, res.stderr[-2000:]
    data = json.loads(out.read_text())
    for feed in ('true', 'predicted'):
        row = data['by_feed'][feed]['physics_free']
        assert all(k in row for k in KEYS)
        assert math.isfinite(row['p50_plan_ms'])
    assert 'returned_rate' in data['by_feed']['predicted']['physics_free']
    assert '| physics_free |' in res.stdout


def test_the_paper_protocol_section_takes_the_all_learned_rows_of_the_ablation():
    from pp_bench.racket import format_paper_protocol, paper_protocol, PAPER_FIGURES_MM

    def row(mean):
        return {'mean_mm': mean, 'sd_mm': 1.0, 'p95_mm': 2.0 * mean, 'landed': 0.5}
    ab = {'test_file': 'f.npz', 'test_seed': 3002, 'n': 900, 'rows': {
        'cascade_paper': {'0001': row(10.0), '1111': row(250.0)},
        'cascade_spin': {'1111': row(40.0)},
        'lwr': {'001': row(30.0), '111': row(420.0)}}}
    pp = paper_protocol(ab)
    assert pp['test_seed'] == 3002 and set(pp['rows']) == {'cascade_paper', 'lwr'}
    assert pp['rows']['cascade_paper']['mean_error_mm'] == 250.0
    assert pp['rows']['lwr']['mean_error_mm'] == 420.0
    assert pp['rows']['lwr']['paper_mean_error_mm'] == PAPER_FIGURES_MM['lwr'] == 285.2
    assert '| cascade_paper | 250.0 |' in format_paper_protocol(pp)
