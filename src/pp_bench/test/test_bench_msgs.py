"""`pp bench msgs`: every pp_msgs type filled, round-tripped and timed (few repetitions)."""

import argparse
import json

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from pp_bench.commands import add_bench_parser
from pp_bench.msgs import bench_msgs, Filler, format_msgs, MESSAGES, percentile
from pp_msgs.msg import PredictedTrajectory


def test_every_message_is_measured_with_positive_times_and_its_size():
    res = bench_msgs(reps=20, warmup=2, samples=8)
    assert (res['reps'], res['warmup'], res['samples']) == (20, 2, 8)
    assert [r['type'] for r in res['messages']] == [f'pp_msgs/msg/{m}' for m in MESSAGES]
    for r in res['messages']:
        assert r['size_bytes'] > 0, r['type']
        for part in ('serialize_us', 'deserialize_us', 'total_us'):
            assert 0.0 < r[part]['median'] <= r[part]['p99'], (r['type'], part)
        assert r['total_us']['min'] <= r['total_us']['median']
    table = format_msgs(res)
    assert '| PredictedTrajectory |' in table and 'total p99' in table


def test_the_trajectory_is_filled_per_sample():
    msg = Filler(samples=5).message(PredictedTrajectory)
    assert len(msg.sample_times) == 5
    assert len(msg.positions) == len(msg.velocities) == 15
    assert msg.strike_valid and msg.strike_spin_valid and all(msg.strike_spin_covariance)
    assert deserialize_message(serialize_message(msg), PredictedTrajectory) == msg
    # the same seed fills the same message
    assert Filler(samples=5).message(PredictedTrajectory) == msg


def test_percentile_is_the_nearest_rank():
    values = list(range(1, 101))
    assert (percentile(values, 0.5), percentile(values, 0.99), percentile(values, 1.0)) == (
        50, 99, 100)
    assert percentile([3.0], 0.99) == 3.0


def test_the_command_prints_the_table_and_writes_json(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog='pp')
    add_bench_parser(parser.add_subparsers(dest='command'))
    out = tmp_path / 'msgs.json'
    args = parser.parse_args(['bench', 'msgs', '--reps', '5', '--samples', '4',
                              '--json', str(out)])
    assert args.handler(args) == 0
    assert '| StrikeGoal |' in capsys.readouterr().out
    figures = json.loads(out.read_text())
    assert figures['reps'] == 5 and len(figures['messages']) == len(MESSAGES)
    with pytest.raises(ValueError, match='--reps must be > 0'):
        args.handler(parser.parse_args(['bench', 'msgs', '--reps', '0']))
