"""The recorder node in a real graph: a probe publishes BallState (reliable) and
BallDetection (best effort) to a recorder process; the bag is complete after SIGINT and
SIGTERM, and readable up to its last flushed chunk after SIGKILL (pp_bag.recover)."""

import json
import signal

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.duration import Duration
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML

from pp_bag.recover import recover, scan_mcap
from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_common.ros_qos import LATCHED_QOS, SENSOR_QOS, STREAM_QOS
from pp_msgs.msg import BallDetection, BallState, RefereeResult

STATE, DETECTION, LATE = '/ball_state', '/cam1/detections', '/referee'


def state(i: int) -> BallState:
    m = BallState()
    m.header.frame_id, m.trajectory_id = 'table', i
    m.position.x, m.position.z, m.velocity.x = i / 8.0, 0.25, -5.5
    m.cameras = ['cam1', 'cam2']
    return m


def det(i: int) -> BallDetection:
    m = BallDetection()
    m.header.frame_id, m.frame_index, m.found, m.u = 'cam1', i, True, 100.5 + i
    return m


def start_recorder(g: GraphHarness, bag, recorded=(STATE, DETECTION), **params):
    # no diagnostics: the graph holds only the topics these tests publish (a recorder's own
    # /diagnostics would be recorded as any topic is)
    proc = g.start(NodeSpec('recorder', 'pp_bag.recorder_node', parameters={
        'output': str(bag), 'chunk_period': 0.2, 'discovery_period': 0.1,
        'diagnostics_period': 0.0, **params}))
    pubs = {STATE: g.publisher(BallState, STATE, STREAM_QOS),
            DETECTION: g.publisher(BallDetection, DETECTION, SENSOR_QOS)}
    for topic in recorded:
        g.wait_for(lambda p=pubs[topic]: p.get_subscription_count() > 0,
                   f'recorder on {topic}')
    return proc, pubs


def publish(g: GraphHarness, pubs, first: int, n: int, period: float = 0.002):
    """Publish messages first..first+n-1 on both topics, paced, and wait until the
    recorder acknowledged every reliable one."""
    for i in range(first, first + n):
        pubs[STATE].publish(state(i))
        pubs[DETECTION].publish(det(i))
        g.spin_once(period)
    assert pubs[STATE].wait_for_all_acked(Duration(seconds=10.0))


def end(proc, signum, timeout: float = 15.0) -> int:
    proc.popen.send_signal(signum)
    return proc.popen.wait(timeout)


def check_contents(bag, mcap_file, n_states: int, first: int = 0):
    """Both readers see the same messages, equal to the ones published."""
    with Reader(bag) as reader:
        raw = {}
        for conn, _, data in reader.messages():
            raw.setdefault(conn.topic, []).append(data)
    with open(mcap_file, 'rb') as f:
        decoded = {}
        for _, channel, _, msg in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append(msg)
    assert len(raw[STATE]) == len(decoded[STATE]) == n_states
    for i, (data, msg) in enumerate(zip(raw[STATE], decoded[STATE])):
        assert deserialize_message(data, BallState) == state(first + i)
        assert (msg.trajectory_id, msg.position.x, list(msg.cameras)) == \
            (first + i, (first + i) / 8.0, ['cam1', 'cam2'])
    assert len(raw[DETECTION]) == len(decoded[DETECTION]) > 0
    for data, msg in zip(raw[DETECTION], decoded[DETECTION]):
        sent = det(msg.frame_index)
        assert deserialize_message(data, BallDetection) == sent
        assert (msg.u, msg.found, msg.header.frame_id) == (sent.u, True, 'cam1')
    return {t: len(v) for t, v in raw.items()}


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_recorder_closes_the_bag_on_sigint_and_sigterm(tmp_path, signum):
    n, bag = 200, tmp_path / 'bag'
    with GraphHarness(tmp_path / 'logs') as g:
        proc, pubs = start_recorder(g, bag)
        publish(g, pubs, 0, n)
        # a topic that appears later, latched: found by discovery, its last message kept
        late = g.publisher(RefereeResult, LATE, LATCHED_QOS)
        late.publish(RefereeResult(trajectory_id=7, detail='late'))
        g.wait_for(lambda: late.get_subscription_count() > 0, f'recorder on {LATE}')
        assert late.wait_for_all_acked(Duration(seconds=10.0))
        # acknowledged is not yet taken by the recorder's executor: wait for the file
        g.wait_for(lambda: flushed(bag).get(STATE) == n and flushed(bag).get(LATE) == 1,
                   'every reliable message flushed to the file', timeout=10.0)
        hash_offered = str(g.node.get_publishers_info_by_topic(STATE)[0].topic_type_hash)
        assert end(proc, signum) == 0
    report = json.loads((bag / 'recording.json').read_text())['topics']
    assert set(report) == {STATE, DETECTION, LATE}   # all but /rosout, /parameter_events
    assert report[LATE] == {'type': 'pp_msgs/msg/RefereeResult', 'received': 1, 'written': 1}
    assert report[STATE] == {'type': 'pp_msgs/msg/BallState', 'received': n, 'written': n}
    assert report[DETECTION]['received'] == report[DETECTION]['written'] > 0
    counts = check_contents(bag, bag / 'bag.mcap', n)
    assert counts == {STATE: n, DETECTION: report[DETECTION]['written'], LATE: 1}
    with Reader(bag) as reader:
        (_, _, data), = reader.messages([c for c in reader.connections if c.topic == LATE])
    assert deserialize_message(data, RefereeResult) == RefereeResult(trajectory_id=7,
                                                                     detail='late')
    log = proc.log_path.read_text()
    assert f'{STATE}: received {n}, written {n}' in log
    info = YAML(typ='safe').load((bag / 'metadata.yaml').read_text())
    topics = {t['topic_metadata']['name']: t['topic_metadata']
              for t in info['rosbag2_bagfile_information']['topics_with_message_count']}
    assert topics[STATE]['type_description_hash'] == hash_offered
    assert topics[STATE]['offered_qos_profiles'][0]['reliability'] == 'reliable'
    assert topics[DETECTION]['offered_qos_profiles'][0]['reliability'] == 'best_effort'
    assert topics[LATE]['offered_qos_profiles'][0]['durability'] == 'transient_local'


def test_a_killed_recorder_leaves_a_recoverable_bag(tmp_path):
    n, bag = 100, tmp_path / 'bag'
    with GraphHarness(tmp_path / 'logs') as g:
        proc, pubs = start_recorder(g, bag, recorded=[STATE], exclude=[DETECTION])
        publish(g, pubs, 0, n, period=0.01)          # about 1 s: several chunks
        g.wait_for(lambda: flushed(bag).get(STATE) == n, f'{n} states flushed to the file',
                   timeout=10.0)
        publish(g, pubs, n, 20, period=0.0)          # some still pending at the kill
        assert end(proc, signal.SIGKILL) == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()
    assert len(scan_mcap(bag / 'bag.mcap').chunks) >= 4
    with pytest.raises(Exception):
        Reader(bag).open()
    counts = recover(bag)
    assert set(counts) == {STATE}                    # the excluded topic is not recorded
    assert n <= counts[STATE] <= n + 20
    with Reader(bag) as reader:
        got = [deserialize_message(d, BallState) for _, _, d in reader.messages()]
    assert got == [state(i) for i in range(counts[STATE])]
    with open(bag / 'bag.mcap', 'rb') as f:
        via_mcap = [m.trajectory_id for _, _, _, m in make_reader(
            f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    assert via_mcap == list(range(counts[STATE]))


def flushed(bag):
    """Messages per topic in the complete chunks of the bag's file."""
    scan = scan_mcap(bag / 'bag.mcap')
    return {scan.channels[c].topic: k for c, k in scan.counts().items()}


@pytest.mark.parametrize('params, reason', [
    ({}, 'exists already'),
    ({'chunk_period': 100.0}, 'chunk_period out of range'),
], ids=['existing_output', 'out_of_range'])
def test_recorder_refuses_bad_configuration_in_one_line(tmp_path, params, reason):
    (tmp_path / 'bag').mkdir()
    output = str(tmp_path / ('bag' if not params else 'new'))
    with GraphHarness(tmp_path / 'logs') as g:
        proc = g.start(NodeSpec('recorder', 'pp_bag.recorder_node',
                                parameters={'output': output, **params}))
        assert proc.popen.wait(20) == 2
    lines = [x for x in proc.log_path.read_text().splitlines() if x.strip()]
    assert len(lines) == 1 and reason in lines[0] and 'bad configuration' in lines[0]
    assert not (tmp_path / 'new').exists()
