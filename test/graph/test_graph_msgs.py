"""Every pp_msgs type crosses real processes over Fast DDS, as objects and as raw bytes."""

import random

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from pp_bringup.processes import NodeDied, NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_msgs.msg import (BallDetection, BallState, PredictedTrajectory, RefereeResult,
                         StrikeGoal)

TYPES = [BallDetection, BallState, PredictedTrajectory, StrikeGoal, RefereeResult]


def fill(msg, rng: random.Random, depth: int = 0):
    """Give every field of `msg` a non-default value (recursively, arrays of 3)."""
    for name, type_str in msg.get_fields_and_field_types().items():
        setattr(msg, name, value_for(type_str, getattr(msg, name), rng, depth))
    return msg


def value_for(type_str, current, rng, depth):
    base = type_str.split('[')[0].split('<')[0]
    if type_str.startswith('sequence<'):
        inner = type_str[len('sequence<'):-1]
        return [value_for(inner, None, rng, depth) for _ in range(3)]
    if '[' in type_str:
        n = int(type_str.split('[')[1].rstrip(']'))
        return [value_for(base, None, rng, depth) for _ in range(n)]
    if base == 'boolean':
        return True
    if base in ('double', 'float'):
        return float(rng.randint(1, 1000)) / 8.0
    if base.startswith('uint') or base == 'octet':
        return rng.randint(1, 200)
    if base.startswith('int'):
        return rng.randint(-100, 100)
    if base == 'string':
        return f'text{rng.randint(0, 99)}'
    module, _, cls = base.rpartition('/')
    pkg = module.split('/')[0]
    mod = __import__(f'{pkg}.msg', fromlist=[cls])
    return fill(getattr(mod, cls)(), rng, depth + 1)


def test_fill_sets_every_field():
    msg = fill(PredictedTrajectory(), random.Random(1))
    assert msg.predictor and len(msg.positions) == 3 and msg.strike_valid
    assert msg != PredictedTrajectory()
    # the strike goal's nested fields too: pose, angular velocity, deadline, goal id
    goal = fill(StrikeGoal(), random.Random(2))
    default = StrikeGoal()
    for name in ('racket_pose', 'racket_velocity', 'racket_angular_velocity', 'deadline',
                 'hit_time', 'goal_id', 'status', 'reason'):
        assert getattr(goal, name) != getattr(default, name), name
    assert goal.racket_pose.orientation != default.racket_pose.orientation


def test_every_message_type_crosses_processes(tmp_path):
    rng = random.Random(7)
    with GraphHarness(tmp_path) as g:
        pubs, sent = {}, {}
        for cls in TYPES:
            name = cls.__name__
            g.start(NodeSpec(f'relay_{name.lower()}', 'pp_bringup.relay_node', parameters={
                'input_topic': f'in/{name}', 'output_topic': f'out/{name}',
                'message_type': f'pp_msgs/msg/{name}'}))
            g.subscribe(cls, f'out/{name}')
            g.subscribe(cls, f'out/{name}', raw=True)
            pubs[name] = g.publisher(cls, f'in/{name}')
            sent[name] = fill(cls(), rng)
        for name, pub in pubs.items():
            g.wait_for(lambda p=pub: p.get_subscription_count() > 0, f'relay of {name}')
            g.wait_for_publishers(f'out/{name}')
        for cls in TYPES:
            name = cls.__name__
            # discovery matches each direction on its own: the relay's copy of a message it
            # got before its publisher matched our subscriptions is lost, so the same
            # message goes again until both copies come back
            g.warm_up(lambda k, n=name: pubs[n].publish(sent[n]),
                      lambda: any(isinstance(m, bytes) for m in g.received[f'out/{name}']) and
                      any(isinstance(m, cls) for m in g.received[f'out/{name}']),
                      f'object and raw copies of {name}', tries=20, timeout=1.0, drain=0.0)
            objs = [m for m in g.received[f'out/{name}'] if isinstance(m, cls)]
            raws = [m for m in g.received[f'out/{name}'] if isinstance(m, bytes)]
            assert objs[0] == sent[name], name
            # CDR alignment padding bytes are unspecified, so compare length and content.
            # the wire may pad the payload to a multiple of 4 bytes (a message ending in a
            # byte sequence: StrikeGoal's signature)
            size = len(serialize_message(sent[name]))
            assert len(raws[0]) in (size, size + (-size) % 4), name
            assert deserialize_message(raws[0], cls) == sent[name], name
        codes = g.stop()
    assert codes == {f'relay_{c.__name__.lower()}': 0 for c in TYPES}


def test_harness_reports_a_node_that_dies(tmp_path):
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('bad_relay', 'pp_bringup.relay_node',
                         parameters={'message_type': 'pp_msgs/msg/NoSuchType'}))
        with pytest.raises(NodeDied, match=r"(?s)'bad_relay'.*exited with code 2.*NoSuchType"):
            g.wait_for(lambda: False, 'nothing', timeout=30)
