"""`pp bench auth`: signing and verifying a realistic strike goal timed (few repetitions)."""

import argparse
import json

from pp_bench.auth import bench_auth, format_auth, realistic_goal, SIGN_TARGET_MS
from pp_bench.commands import add_bench_parser
from pp_racket.goal_auth import goal_digest_input


def test_every_step_is_timed_and_every_signed_goal_verifies():
    res = bench_auth(reps=50, warmup=5)
    assert set(res['rows']) == {'encode', 'sign', 'verify'} and res['all_verified']
    for r in res['rows'].values():
        assert 0.0 < r['median_ms'] <= r['p99_ms'] and r['goals_per_s'] > 0 and r['n'] == 50
    assert res['goal_bytes'] == len(goal_digest_input(realistic_goal())) + 8   # + key id
    assert res['sign_target_ms'] == SIGN_TARGET_MS
    table = format_auth(res)
    assert '| sign (GoalSigner.sign) |' in table and 'against the target 0.05 ms' in table


def test_the_command_prints_the_table_and_writes_json(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog='pp')
    add_bench_parser(parser.add_subparsers(dest='command'))
    out = tmp_path / 'auth.json'
    args = parser.parse_args(['bench', 'auth', '--reps', '20', '--json', str(out)])
    assert args.handler(args) == 0
    assert '| verify (GoalVerifier.verify) |' in capsys.readouterr().out
    figures = json.loads(out.read_text())
    assert figures['reps'] == 20 and figures['rows']['sign']['n'] == 20
