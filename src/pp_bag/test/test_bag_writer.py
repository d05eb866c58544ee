"""The bag writer, its type store and recover(): real pp_msgs CDR, read back by rosbags and
by the independent `mcap` reader (with its ROS 2 decoder)."""

import array
import os
import shutil

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rclpy.serialization import serialize_message
from rosbags.interfaces import QosDurability, QosReliability, QosTime
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

from pp_bag import typestore
from pp_bag.recover import recover, scan_mcap
from pp_bag.writer import BagWriter, qos_from_profile
from pp_bag.ros_topics import selected, subscription_qos
from pp_common.ros_qos import LATCHED_QOS, STREAM_QOS
from pp_msgs.msg import BallDetection, BallState

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
TOPICS = {'/ball_state': ('pp_msgs/msg/BallState', STREAM_QOS),
          '/detections': ('pp_msgs/msg/BallDetection', qos_profile_sensor_data)}


def ball_state(i: int) -> BallState:
    m = BallState()
    m.header.stamp.sec, m.header.stamp.nanosec = 1000 + i, 125 * i
    m.header.frame_id = 'table'
    m.trajectory_id = i // 10
    m.position.x, m.position.y, m.position.z = i / 8.0, -i / 16.0, 0.25
    m.velocity.x, m.velocity_valid = -5.5, bool(i % 2)
    m.position_covariance = [float(k) / 4.0 for k in range(9)]
    m.cameras = [f'cam{k}' for k in range(i % 3)]
    m.reprojection_error = 0.375
    return m


def detection(i: int) -> BallDetection:
    m = BallDetection()
    m.header.stamp.sec, m.header.frame_id = i, 'cam1'
    m.frame_index, m.found = 10 * i, True
    m.u, m.v, m.radius, m.score = 320.5 + i, 256.25, 6.5, 0.75
    return m


MAKE = {'/ball_state': ball_state, '/detections': detection}


def same(expected, got, path='msg'):
    """Assert that a decoded message (rosbags or mcap_ros2 object) equals an rclpy one."""
    if hasattr(expected, 'get_fields_and_field_types'):
        for name in expected.get_fields_and_field_types():
            same(getattr(expected, name), getattr(got, name), f'{path}.{name}')
    elif isinstance(expected, (list, tuple, array.array, np.ndarray)):
        assert len(expected) == len(got), path
        for k, (e, g) in enumerate(zip(expected, got)):
            same(e, g, f'{path}[{k}]')
    else:
        assert expected == got, f'{path}: {expected!r} != {got!r}'


def write_bag(path, n=40, spacing_ms=20, chunk_period=0.1):
    """A bag of n BallState and n BallDetection messages, `spacing_ms` apart."""
    w = BagWriter(path, chunk_period=chunk_period)
    for topic, (msgtype, qos) in TOPICS.items():
        w.add_topic(topic, msgtype, [qos_from_profile(qos)])
    for i in range(n):
        for k, topic in enumerate(TOPICS):
            w.write(topic, T0 + i * spacing_ms * MS + k, serialize_message(MAKE[topic](i)))
    return w


def read_rosbags(path):
    store = typestore.typestore()
    out = {}
    with Reader(path) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, store.deserialize_cdr(raw,
                                                                            conn.msgtype)))
        conns = {c.topic: c for c in reader.connections}
    return out, conns


def read_mcap(mcap_file):
    out = {}
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
        summary = reader.get_summary()
    return out, summary


def test_typestore_has_jazzy_and_pp_msgs():
    store = typestore.typestore()
    assert store is typestore.typestore()                     # cached
    for t in ('pp_msgs/msg/BallState', 'pp_msgs/msg/StrikeGoal', 'sensor_msgs/msg/Image',
              'visualization_msgs/msg/MarkerArray', 'rosgraph_msgs/msg/Clock'):
        assert t in store.fielddefs, t
    msgdef, _ = store.generate_msgdef('pp_msgs/msg/BallState', ros_version=2)
    assert msgdef.startswith('std_msgs/Header header\n')
    assert '=' * 80 + '\nMSG: geometry_msgs/Point\n' in msgdef
    assert typestore.msg_dir('pp_msgs').name == 'msg'


def test_ensure_type_registers_installed_packages_with_dependencies():
    store = get_typestore(Stores.EMPTY)
    typestore.ensure_type(store, 'pp_msgs/msg/PredictedTrajectory')
    for dep in ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time',
                'geometry_msgs/msg/Point', 'geometry_msgs/msg/Vector3'):
        assert dep in store.fielddefs, dep
    assert store.hash_rihs01('pp_msgs/msg/BallState') == \
        typestore.typestore().hash_rihs01('pp_msgs/msg/BallState')
    with pytest.raises(ValueError, match="'pp_msgs/msg/NoSuch'"):
        typestore.ensure_type(store, 'pp_msgs/msg/NoSuch')
    with pytest.raises(ValueError, match="'no_such_msgs'"):
        typestore.ensure_type(store, 'no_such_msgs/msg/X')


def test_qos_from_rclpy_profiles():
    q = qos_from_profile(qos_profile_sensor_data)
    assert q.reliability == QosReliability.BEST_EFFORT and q.depth == 5
    assert q.durability == QosDurability.VOLATILE
    q = qos_from_profile(LATCHED_QOS)
    assert q.reliability == QosReliability.RELIABLE
    assert q.durability == QosDurability.TRANSIENT_LOCAL
    infinite = QoSProfile(depth=1)
    infinite.deadline = infinite.lifespan  # rclpy's default: 0 ns (system default)
    assert qos_from_profile(infinite).deadline == QosTime(0, 0)

    class Discovered:                       # what get_publishers_info_by_topic reports
        history, depth, reliability, durability, liveliness = 3, 0, 1, 2, 1
        deadline = lifespan = liveliness_lease_duration = 2 ** 63 - 1
        avoid_ros_namespace_conventions = False
    q = qos_from_profile(Discovered)
    assert q.deadline == QosTime(9223372036, 854775807)      # as ros2 bag writes infinity


def test_bag_round_trip_rosbags_and_mcap_readers(tmp_path):
    n = 40
    w = write_bag(tmp_path / 'bag', n=n)
    assert w.close() == {'/ball_state': n, '/detections': n}
    assert w.close() == {'/ball_state': n, '/detections': n}  # twice is harmless
    mcap_file = tmp_path / 'bag' / 'bag.mcap'
    assert w.mcap_path == mcap_file

    got, conns = read_rosbags(tmp_path / 'bag')
    via_mcap, summary = read_mcap(mcap_file)
    for topic, (msgtype, qos) in TOPICS.items():
        assert len(got[topic]) == len(via_mcap[topic]) == n
        for i, ((t, msg), (t2, msg2)) in enumerate(zip(got[topic], via_mcap[topic])):
            assert t == t2
            same(MAKE[topic](i), msg, topic)
            same(MAKE[topic](i), msg2, topic)
        assert conns[topic].msgtype == msgtype
        assert conns[topic].ext.offered_qos_profiles == [qos_from_profile(qos)]
    assert summary.statistics.message_count == 2 * n

    # schemas as ros2 bag stores them: ros2msg text with its dependencies after ===== lines
    store = typestore.typestore()
    schemas = {s.name: s for s in summary.schemas.values()}
    for msgtype, _ in TOPICS.values():
        assert schemas[msgtype].encoding == 'ros2msg'
        assert schemas[msgtype].data.decode() == store.generate_msgdef(msgtype,
                                                                       ros_version=2)[0]
    channels = {c.topic: c for c in summary.channels.values()}
    assert channels['/detections'].message_encoding == 'cdr'
    assert parse_qos(channels['/detections'].metadata['offered_qos_profiles']) == \
        [qos_from_profile(qos_profile_sensor_data)]

    info = YAML(typ='safe').load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    ball = topics['/ball_state']
    assert ball['message_count'] == n
    assert ball['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'reliable'
    assert ball['topic_metadata']['offered_qos_profiles'][0]['depth'] == 100
    assert ball['topic_metadata']['type_description_hash'] == \
        store.hash_rihs01('pp_msgs/msg/BallState')


def test_chunks_are_flushed_every_chunk_period(tmp_path):
    """rosbags alone would keep everything in one pending chunk (< 1 MiB); the writer
    closes a chunk per chunk_period of data and flushes it to the file. This fails if
    rosbags changes the internals BagWriter relies on (bag_writer._McapChunks)."""
    n, spacing = 40, 20                         # 0.8 s of data, chunks of 0.1 s
    w = write_bag(tmp_path / 'bag', n=n, spacing_ms=spacing, chunk_period=0.1)
    scan = scan_mcap(w.mcap_path)               # the file as a SIGKILL would leave it
    assert not scan.complete
    assert w.chunks_closed == len(scan.chunks) == 7
    for chunk in scan.chunks:
        assert chunk.message_end_time - chunk.message_start_time <= 100 * MS
    flushed = sum(scan.counts().values())
    assert 2 * n - 2 * 100 // spacing <= flushed < 2 * n      # the last < 0.1 s pending
    assert not w.flush_due(T0 + (n - 1) * spacing * MS)       # pending chunk still young
    assert w.flush_due(T0 + (n + 10) * spacing * MS)          # data stopped: flushed
    assert sum(scan_mcap(w.mcap_path).counts().values()) == 2 * n
    w.close()
    assert sum(scan_mcap(w.mcap_path).counts().values()) == 2 * n


def _cut_points(mcap_file):
    """Byte offsets to truncate a closed bag at, as a kill at that moment would have."""
    scan = scan_mcap(mcap_file)
    c = scan.chunks[3]
    return {'mid_chunk': (c.start + c.end) // 2, 'after_chunk': c.end,
            'mid_message_index': c.end + 7, 'after_message_index': c.index_end,
            'mid_summary': os.path.getsize(mcap_file) - 50}


@pytest.mark.parametrize('where', ['mid_chunk', 'after_chunk', 'mid_message_index',
                                   'after_message_index', 'mid_summary'])
def test_recover_after_kill(tmp_path, where):
    n = 40
    w = write_bag(tmp_path / 'full', n=n)
    w.close()
    full = scan_mcap(w.mcap_path)
    cut = _cut_points(w.mcap_path)[where]
    bag = tmp_path / 'killed'
    bag.mkdir()
    data = w.mcap_path.read_bytes()[:cut]
    (bag / 'killed.mcap').write_bytes(data)
    complete = [c for c in full.chunks if c.end <= cut]
    expected = sum(len(m) for c in complete for m in c.messages.values())
    with pytest.raises(Exception):
        Reader(bag).open()                      # no metadata.yaml, no footer

    counts = recover(bag)
    assert sum(counts.values()) == expected
    kept = {'mid_chunk': 3, 'mid_summary': len(full.chunks)}.get(where, 4)
    assert len(complete) == kept and 0 < expected <= 2 * n
    got, conns = read_rosbags(bag)
    via_mcap, summary = read_mcap(bag / 'killed.mcap')
    assert summary.statistics.message_count == expected
    for topic in TOPICS:
        assert len(got.get(topic, [])) == len(via_mcap.get(topic, [])) == counts[topic]
        for i, (_, msg) in enumerate(got.get(topic, [])):
            same(MAKE[topic](i), msg, topic)
        for i, (_, msg) in enumerate(via_mcap.get(topic, [])):
            same(MAKE[topic](i), msg, topic)
        assert conns[topic].ext.offered_qos_profiles == [qos_from_profile(TOPICS[topic][1])]
    with open(bag / 'killed.mcap', 'rb') as f:          # every record well formed
        assert sum(1 for _ in StreamReader(f, skip_magic=False).records) > 0
    info = YAML(typ='safe').load((bag / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert info['message_count'] == expected
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert topics['/ball_state']['topic_metadata']['type_description_hash'] == \
        typestore.typestore().hash_rihs01('pp_msgs/msg/BallState')
    # a second recover changes nothing
    before = (bag / 'killed.mcap').read_bytes(), (bag / 'metadata.yaml').read_text()
    assert recover(bag) == counts
    assert before == ((bag / 'killed.mcap').read_bytes(), (bag / 'metadata.yaml').read_text())


def test_recover_leaves_a_complete_bag_alone_and_rewrites_stale_metadata(tmp_path):
    w = write_bag(tmp_path / 'bag', n=10)
    w.close()
    meta = tmp_path / 'bag' / 'metadata.yaml'
    before = w.mcap_path.read_bytes(), meta.read_text()
    assert recover(tmp_path / 'bag') == {'/ball_state': 10, '/detections': 10}
    assert before == (w.mcap_path.read_bytes(), meta.read_text())
    meta.write_text(meta.read_text().replace('message_count: 20', 'message_count: 7'))
    assert recover(tmp_path / 'bag') == {'/ball_state': 10, '/detections': 10}
    with Reader(tmp_path / 'bag') as reader:
        assert reader.message_count == 20
    meta.unlink()
    assert recover(w.mcap_path) == {'/ball_state': 10, '/detections': 10}
    assert meta.is_file()


def test_recover_an_empty_killed_bag(tmp_path):
    w = BagWriter(tmp_path / 'bag')
    w.add_topic('/ball_state', 'pp_msgs/msg/BallState', [qos_from_profile(STREAM_QOS)])
    assert recover(tmp_path / 'bag') == {}              # nothing was flushed yet
    with Reader(tmp_path / 'bag') as reader:
        assert reader.message_count == 0
    os.truncate(w.mcap_path, 0)                         # killed before the header
    assert recover(tmp_path / 'bag') == {}
    with Reader(tmp_path / 'bag') as reader:
        assert reader.message_count == 0


def test_errors_name_the_offending_value(tmp_path):
    (tmp_path / 'exists').mkdir()
    with pytest.raises(ValueError, match='exists already'):
        BagWriter(tmp_path / 'exists')
    with pytest.raises(ValueError, match='chunk_period'):
        BagWriter(tmp_path / 'b0', chunk_period=0.0)
    w = BagWriter(tmp_path / 'b1')
    with pytest.raises(ValueError, match="'/nope' was not added"):
        w.write('/nope', T0, b'')
    w.add_topic('/a', 'std_msgs/msg/String')
    with pytest.raises(ValueError, match="'/a' was added already"):
        w.add_topic('/a', 'std_msgs/msg/String')
    with pytest.raises(ValueError, match='NoSuch'):
        w.add_topic('/b', 'pp_msgs/msg/NoSuch')
    w.close()
    with pytest.raises(ValueError, match='is closed'):
        w.write('/a', T0, b'')
    with pytest.raises(ValueError, match='does not exist'):
        recover(tmp_path / 'nothing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(ValueError, match='expected one .mcap file, found none'):
        recover(tmp_path / 'empty')
    shutil.copy(tmp_path / 'b1' / 'metadata.yaml', tmp_path / 'empty' / 'x.mcap')
    with pytest.raises(ValueError, match='not an MCAP file'):
        recover(tmp_path / 'empty')


def test_topic_selection_and_subscription_qos():
    assert selected('/ball_state', [], [])
    assert not selected('/rosout', [], []) and not selected('/parameter_events', [], [])
    assert selected('/rosout', ['/rosout'], [])
    assert not selected('/cam1/image_raw', [], ['/cam*/image_raw'])
    assert selected('/cam1/detections', ['/cam*/detections'], [])
    assert not selected('/ball_state', ['/cam*/detections'], [])
    best = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    latched = LATCHED_QOS
    q = subscription_qos([STREAM_QOS, best], 1000)
    assert q.reliability == ReliabilityPolicy.BEST_EFFORT and q.depth == 1000
    assert q.history == HistoryPolicy.KEEP_LAST
    assert subscription_qos([STREAM_QOS], 10).reliability == ReliabilityPolicy.RELIABLE
    assert subscription_qos([latched], 10).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert subscription_qos([latched, STREAM_QOS], 10).durability == \
        DurabilityPolicy.VOLATILE
