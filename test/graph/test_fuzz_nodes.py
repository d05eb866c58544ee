"""A fuzz run per node: each node in its own process gets 1,000 fuzzed messages
(one field broken, stamp chaos, extreme values, raw CDR) on each input, must not crash,
must answer a good input correctly afterwards and exit 0 at SIGINT
(`pp bench reliability` runs the same with 10,000)."""

import math

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from pp_bench.reliability import format_cli, format_fuzz, format_safety, missed_targets
from pp_bench.fuzz.messages import Fuzzer, KIND_SHARES, leaves, raw_bytes, TOPICS
from pp_bench.fuzz.nodes import fuzz_node, NODES
from pp_common.config import config_path
from pp_vision.rig import load_rig

N = 1000


def _digest(payload):
    """What a payload is: a message itself; raw CDR by its length (the padding bytes of a
    serialization are unspecified, so a mutated one differs there between runs)."""
    return len(payload) if isinstance(payload, bytes) else repr(payload)


@pytest.mark.parametrize('node', sorted(TOPICS))
def test_fuzzer_is_seeded_and_makes_every_kind(node):
    rig = load_rig(config_path('rigs/paper000.yaml')).scaled(0.5)

    def run(seed):
        return list(Fuzzer(seed, rig=rig).messages(node, 300, now=lambda: 1e9))
    a, b = run(5), run(5)
    assert [(k, t, _digest(p)) for k, t, p in a] == [(k, t, _digest(p)) for k, t, p in b]
    assert [(k, _digest(p)) for k, _, p in run(6)] != [(k, _digest(p)) for k, _, p in a]
    assert {k for k, _, _ in a} == {k for k, _ in KIND_SHARES}
    assert {t for _, t, _ in a} == {t for t, _, _ in TOPICS[node]}
    types = {t: cls for t, cls, _ in TOPICS[node]}
    for kind, topic, payload in a:
        if kind == 'raw':
            assert isinstance(payload, bytes) and payload     # never empty (ros_checked)
        else:                           # every message is one the middleware can carry
            assert isinstance(payload, types[topic])
            assert deserialize_message(serialize_message(payload), types[topic]) is not None


def test_broken_fields_are_really_broken():
    rig = load_rig(config_path('rigs/paper000.yaml')).scaled(0.5)
    fuzzer = Fuzzer(3, rig=rig)
    stamps = [p.header.stamp for k, _, p in fuzzer.messages('fusion', 2000) if k == 'stamp']
    assert any(s.sec == 2 ** 31 - 1 for s in stamps) and any(s.sec < 0 for s in stamps)
    assert any(s.nanosec >= 10 ** 9 for s in stamps) and any(s.sec == 0 for s in stamps)
    extreme = [p for k, _, p in Fuzzer(4).messages('predictor', 500) if k == 'extreme']
    assert any(math.isnan(p.position.x) or math.isinf(p.position.x) for p in extreme)
    assert ('header', 'stamp', 'sec') in dict(leaves(extreme[0]))
    assert raw_bytes(__import__('random').Random(1), None)


@pytest.mark.parametrize('node', NODES)
def test_node_survives_the_fuzz_and_answers_after(tmp_path, node):
    r = fuzz_node(node, N, seed=13, log_dir=tmp_path)
    assert r['crashes'] == 0 and r['exit_code'] == 0, r.get('error', r)
    assert r['messages'] == N
    assert r['answered_after'], r
    # the node counted what reached it (a raw CDR it cannot read among them): all of it
    # where the probe waits for pings on a reliable queue (and the recorder, which keeps
    # up); the fusion node's subscription is best effort, the planner keeps one
    assert r['received'] is not None and 0 < r['received'] <= r['sent'], r
    if node in ('detector', 'predictor', 'recorder'):
        assert r['received'] >= r['messages'], r
        assert r.get('pings_unanswered', 0) == 0, r
    else:
        assert r['received'] >= 0.5 * r['messages'], r


def test_the_report_names_every_missed_target():
    fuzz = {'fusion': {'messages': 10, 'sent': 12, 'received': 11, 'crashes': 0,
                       'answered_after': True, 'seconds': 1.0},
            'planner': {'messages': 10, 'sent': 11, 'received': None, 'crashes': 1,
                        'answered_after': False, 'seconds': 2.0}}
    doc = {'fuzz': fuzz, 'safety': {'inputs': 5, 'goals_checked': 4, 'accepted': 1,
                                    'violations': 0, 'crashes': 0, 'seconds': 0.1},
           'cli': {'cases': 3, 'tracebacks': 1, 'failed': ['demo_balls_0'], 'seconds': 2.0}}
    assert missed_targets(doc) == [
        'fuzz planner: 1 crashes, answered after: False',
        "cli: 1 tracebacks, not as expected: ['demo_balls_0']"]
    table = format_fuzz(fuzz)
    assert 'fusion' in table and ' NO ' in table and ' - ' in table
    assert 'demo_balls_0' in format_cli(doc['cli'])
    assert ' 0 ' in format_safety(doc['safety'])
    doc['fuzz']['planner'].update(crashes=0, answered_after=True)
    doc['cli'].update(tracebacks=0, failed=[])
    assert missed_targets(doc) == []
