"""The bag tools and the player's time line on small bags written here (no ROS graph).

Bags are written with the recorder's BagWriter from real pp_msgs messages serialized by
rclpy, exactly as the recorder stores what it receives.
"""

import argparse
import json
import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from pp_bag.cli import add_bag_parser, cmd_bag
from pp_bag.replay import (BagError, open_bag, play_events, PlayConfig, replay_qos,
                           ReplayQos)
from pp_bag.tools import compare, export, info, match_balls, predictions_path
from pp_bag.writer import BagWriter, qos_from_profile
from pp_bench.predict import eval_file
from pp_common.ros_qos import SENSOR_QOS, STREAM_QOS
from pp_common.stamps import to_time
from pp_msgs.msg import BallDetection, BallState, PredictedTrajectory, StrikeGoal
from pp_common.trajectory_io import read_trajectories

T0_NS = 1_700_000_000_000_000_000     # recorded (receive) times: system clock [ns]


def _state(tid, t, p):
    m = BallState()
    m.header.stamp = to_time(t)
    m.header.frame_id = 'table'
    m.trajectory_id = tid
    m.position.x, m.position.y, m.position.z = (float(c) for c in p)
    return m


def _prediction(tid, t, k, strike, predictor='physics/ekf'):
    m = PredictedTrajectory()
    m.header.stamp = to_time(t)
    m.trajectory_id = tid
    m.predictor = predictor
    m.observations_used = k
    m.strike_valid = True
    m.strike_plane_x = 0.4
    m.strike_time = to_time(t + 0.3)
    m.strike_point.x, m.strike_point.y, m.strike_point.z = strike
    m.processing_time = 1e-4
    m.strike_spin_valid = True
    m.strike_spin.y = -150.0
    return m


def _goal(tid, hit):
    m = StrikeGoal()
    m.trajectory_id = tid
    m.status = StrikeGoal.STATUS_OK
    m.hit_point.x, m.hit_point.y, m.hit_point.z = hit
    return m


def write_bag(path, messages):
    """messages: (topic, t_ns, msg, qos) in time order."""
    w = BagWriter(path)
    for topic, _, msg, qos in messages:
        if topic not in w.topics:
            w.add_topic(topic, type(msg).__module__.split('.')[0] + '/msg/'
                        + type(msg).__name__, [qos_from_profile(qos)])
    for topic, t_ns, msg, _ in messages:
        w.write(topic, t_ns, serialize_message(msg))
    return w.close()


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    """Simulated observed flights (the project's CSV) and a bag holding them as BallStates,
    with detections (best effort) and predictions of two predictors' worth of offsets."""
    from pp_sim.dataset import GeneratorConfig, generate
    root = tmp_path_factory.mktemp('session')
    csv = root / 'flights.csv'
    generate(GeneratorConfig(n=4, seed=2101), csv)
    flights = read_trajectories(csv)
    msgs = []
    t_rec = T0_NS
    start = 100.0
    for tr in flights:
        for i, (t, p) in enumerate(zip(tr.t, tr.p)):
            stamp = start + float(t)
            t_rec = T0_NS + int(round(stamp * 1e9)) + 2_000_000     # received 2 ms later
            det = BallDetection()
            det.header.stamp = to_time(stamp)
            det.header.frame_id = 'cam_left'
            det.frame_index = i
            msgs.append(('ball/detections', t_rec - 1_000_000, det, SENSOR_QOS))
            msgs.append(('ball/state', t_rec, _state(tr.traj_id, stamp, p), STREAM_QOS))
            if i >= 9 and i % 10 == 9:
                msgs.append(('ball/prediction', t_rec + 1000,
                             _prediction(tr.traj_id, stamp, i + 1,
                                         (0.4, 0.1 + 0.001 * tr.traj_id, 0.2)), STREAM_QOS))
        msgs.append(('strike_goal', t_rec + 2000, _goal(tr.traj_id, (0.4, 0.1, 0.2)),
                     STREAM_QOS))
        start += float(tr.t[-1]) + 1.0
    bag = root / 'bag'
    written = write_bag(bag, msgs)
    return {'csv': csv, 'flights': flights, 'bag': bag, 'written': written, 'root': root}


def test_info_counts_types_rates_and_recorded_qos(session):
    res = info(session['bag'])
    topics = res['topics']
    assert {k: v['count'] for k, v in topics.items()} == session['written']
    assert topics['ball/state']['type'] == 'pp_msgs/msg/BallState'
    # messages over the span from the first to the last (flights at 169 fps, 1 s apart)
    st = topics['ball/state']
    assert math.isclose(st['rate_hz'], (st['count'] - 1) / (st['last_s'] - st['first_s']),
                        rel_tol=1e-6)
    assert 50.0 < st['rate_hz'] < 169.5
    assert topics['ball/detections']['qos']['reliable'] is False
    assert topics['ball/state']['qos'] == {'reliable': True, 'transient_local': False,
                                           'depth': 100}
    assert topics['strike_goal']['type'] == 'pp_msgs/msg/StrikeGoal'
    assert res['messages'] == sum(session['written'].values())
    assert res['duration_s'] > 4.0 and res['recovered'] is None


def test_export_is_read_back_and_scored_like_the_original(session, tmp_path):
    out = tmp_path / 'rec.csv'
    res = export(session['bag'], out)
    back = read_trajectories(out)
    assert [t.traj_id for t in back] == [t.traj_id for t in session['flights']]
    for a, b in zip(back, session['flights']):
        assert len(a) == len(b)
        np.testing.assert_allclose(a.p, b.p, atol=1e-6)
        np.testing.assert_allclose(a.t - a.t[0], b.t - b.t[0], atol=1e-6)
    assert res['states'] == sum(len(t) for t in back) and res['trajectories'] == 4
    # eval-predict's core scores the recorded session as it scores the simulated file
    rec = eval_file(out, ['physics/paper000'])['physics/paper000']
    orig = eval_file(session['csv'], ['physics/paper000'])['physics/paper000']
    assert rec['n'] == orig['n'] > 0
    assert math.isclose(rec['mean_error_mm'], orig['mean_error_mm'], abs_tol=0.05)
    # the predictions beside it, one row per prediction
    rows = predictions_path(out).read_text().splitlines()
    assert rows[0].startswith('traj_id,stamp,predictor,observations_used,strike_valid')
    assert len(rows) - 1 == res['predictions'] == session['written']['ball/prediction']
    assert rows[1].split(',')[2] == 'physics/ekf'
    row = dict(zip(rows[0].split(','), rows[1].split(',')))
    assert float(row['processing_time_ms']) == 0.1
    assert (row['strike_spin_valid'], float(row['strike_spin_y'])) == ('1', -150.0)


def _shifted_bag(path, session, dy, id_offset=0):
    """Bag B: the session's states, predictions moved by dy [m], ids shifted."""
    msgs = []
    with open_bag(session['bag']) as bag:
        from pp_bag.tools import read_messages
        for topic in ('ball/state', 'ball/prediction', 'strike_goal'):
            for t, m in read_messages(bag, topic):
                m.trajectory_id += id_offset
                if topic == 'ball/prediction':
                    m.strike_point.y += dy
                    m.predictor = 'physics/paper000'
                if topic == 'strike_goal':
                    m.hit_point.z += 2 * dy
                msgs.append((topic, t, m, STREAM_QOS))
    msgs.sort(key=lambda x: x[1])
    write_bag(path, msgs)
    return path


@pytest.mark.parametrize('id_offset,how', [(0, 'id'), (7, 'time')])
def test_compare_reports_per_ball_strike_point_differences(session, tmp_path, id_offset,
                                                           how):
    b = _shifted_bag(tmp_path / 'b', session, 0.005, id_offset)
    res = compare(session['bag'], b)
    assert len(res['per_ball']) == 4 and not res['only_in_a'] and not res['only_in_b']
    for row in res['per_ball']:
        assert row['matched_by'] == how and row['ball_b'] == row['ball_a'] + id_offset
        for key in ('k10_mm', 'k30_mm', 'last_mm'):
            assert math.isclose(row[key], 5.0, abs_tol=1e-6)
        assert math.isclose(row['goal_mm'], 10.0, abs_tol=1e-6)
    assert res['summary']['k10_mm']['n'] == 4
    assert math.isclose(res['summary']['k30_mm']['p95'], 5.0, abs_tol=1e-6)
    assert res['predictor_a'] == ['physics/ekf'] and res['predictor_b'] == ['physics/paper000']
    same = compare(session['bag'], session['bag'])
    assert all(r['last_mm'] == 0.0 for r in same['per_ball'])


def test_match_balls_by_id_then_by_time_overlap():
    a = {0: (0.0, 1.0), 1: (2.0, 3.0), 2: (5.0, 6.0)}
    b = {0: (0.1, 0.9), 5: (2.2, 3.1), 9: (10.0, 11.0)}
    assert match_balls(a, b) == [(0, 0, 'id'), (1, 5, 'time')]


def test_replay_qos_from_the_offered_profiles():
    from pp_common.ros_qos import LATCHED_QOS
    be, rel = qos_from_profile(SENSOR_QOS), qos_from_profile(STREAM_QOS)
    assert replay_qos([be]) == ReplayQos(reliable=False, transient_local=False, depth=100)
    assert replay_qos([rel]) == ReplayQos(reliable=True, transient_local=False, depth=100)
    assert replay_qos([be, rel]).reliable is True       # serves both kinds of subscriber
    assert replay_qos([]) == ReplayQos(reliable=True, transient_local=False, depth=100)
    # what discovery reports of a remote publisher (and the recorder stores): depth 0
    latched = qos_from_profile(LATCHED_QOS)._replace(depth=0)
    assert replay_qos([latched]) == ReplayQos(reliable=True, transient_local=True, depth=1)
    assert replay_qos([latched, rel]).transient_local is False


def _timeline_bag(path):
    msgs = [('a', T0_NS + k * 10_000_000, _state(0, k * 0.01, (0, 0, 0)), STREAM_QOS)
            for k in range(11)]
    msgs += [('b', T0_NS + 5_000_000, _state(1, 0.0, (0, 0, 0)), STREAM_QOS)]
    write_bag(path, sorted(msgs, key=lambda m: m[1]))
    return open_bag(path)


def test_play_events_keep_the_recorded_spacing_scaled_by_rate(tmp_path):
    with _timeline_bag(tmp_path / 'bag') as bag:
        evs = list(play_events(bag, PlayConfig(rate=2.0)))
        assert [e.topic for e in evs[:3]] == ['a', 'b', 'a']
        np.testing.assert_allclose([e.offset for e in evs if e.topic == 'a'],
                                   np.arange(11) * 0.005, atol=1e-9)
        # topic selection and start offset
        evs = list(play_events(bag, PlayConfig(topics=('a',), start_offset=0.03)))
        assert len(evs) == 8 and evs[0].offset == 0.0 and evs[0].t_ns == T0_NS + 30_000_000
        # loop: the second pass follows the first, one mean interval after its last message
        it = play_events(bag, PlayConfig(topics=('/a',), loop=True))
        offsets = [next(it).offset for _ in range(22)]
        assert math.isclose(offsets[11], 0.11, abs_tol=1e-9) and offsets[21] > offsets[20]
        # /clock at 100 Hz of wall time over 0.2 s (0.1 s of bag at rate 0.5), 5 ms apart
        evs = list(play_events(bag, PlayConfig(rate=0.5, topics=('a',), clock_rate=100.0)))
        ticks = [e for e in evs if e.is_clock_tick]
        assert len(ticks) == 21 and ticks[1].t_ns - ticks[0].t_ns == 5_000_000
        assert all(x.offset <= y.offset for x, y in zip(evs, evs[1:]))
        with pytest.raises(BagError, match="topic 'nope' is not in bag"):
            bag.select(['nope'])
        with pytest.raises(BagError, match='past the end'):
            next(play_events(bag, PlayConfig(start_offset=5.0)))
    with pytest.raises(ValueError, match='rate'):
        PlayConfig(rate=0.0)


def test_a_bag_without_metadata_is_reindexed(session, tmp_path):
    import shutil
    bag = tmp_path / 'killed'
    shutil.copytree(session['bag'], bag)
    (bag / 'metadata.yaml').unlink()
    res = info(bag)
    assert res['recovered'] == session['written']
    assert {k: v['count'] for k, v in res['topics'].items()} == session['written']


def _cli(argv):
    parser = argparse.ArgumentParser(prog='pp')
    add_bag_parser(parser.add_subparsers(dest='command'))
    return cmd_bag(parser.parse_args(argv))


def test_cli_tables_json_and_one_line_errors(session, tmp_path, capsys):
    out = tmp_path / 'info.json'
    assert _cli(['bag', 'info', str(session['bag']), '--json', str(out)]) == 0
    text = capsys.readouterr().out
    assert '| topic | type | count | rate [Hz] | QoS |' in text and '| ball/state |' in text
    assert json.loads(out.read_text())['topics']['strike_goal']['count'] == 4
    assert _cli(['bag', 'export', str(session['bag']), '--out', str(tmp_path / 'x.csv')]) == 0
    assert 'pp eval-predict' in capsys.readouterr().out
    assert _cli(['bag', 'compare', str(session['bag']), str(session['bag']), '--json',
                 str(tmp_path / 'c.json')]) == 0
    assert '| difference | balls | mean [mm] | p95 [mm] | max [mm] |' in capsys.readouterr().out
    empty = tmp_path / 'empty'
    empty.mkdir()
    for argv, what in [(['info', str(tmp_path / 'missing')], 'does not exist'),
                       (['info', str(empty)], 'is not a bag'),
                       (['export', str(session['bag']), '--out', str(tmp_path / 'y.csv'),
                         '--states', 'nope'], "no topic 'nope'"),
                       (['play', str(session['bag']), '--topics', 'nope'], "'nope' is not in"),
                       (['play', str(session['bag']), '--rate', '-1'], 'rate')]:
        assert _cli(['bag'] + argv) == 2, argv
        err = capsys.readouterr().err
        assert what in err and len(err.strip().splitlines()) == 1, err


#: PredictedTrajectory of pp_msgs contract v1 (comments left out)
V1_PREDICTED_TRAJECTORY = '''std_msgs/Header header
uint32 trajectory_id
string predictor
uint32 observations_used
float64[] sample_times
geometry_msgs/Point[] points
geometry_msgs/Vector3[] velocities
bool bounce_valid
builtin_interfaces/Time bounce_time
geometry_msgs/Point bounce_point
bool strike_valid
float64 strike_plane_x
builtin_interfaces/Time strike_time
geometry_msgs/Point strike_point
geometry_msgs/Vector3 strike_velocity
float64[9] strike_point_covariance
float64 latency
'''


def test_a_topic_of_another_contract_version_is_refused_by_name(session, tmp_path, capsys):
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores
    from pp_bag.typestore import ensure_type
    v1 = get_typestore(Stores.ROS2_JAZZY)
    v1.register(get_types_from_msg(V1_PREDICTED_TRAJECTORY, 'pp_msgs/msg/PredictedTrajectory'))
    ensure_type(v1, 'pp_msgs/msg/BallState')
    bag = tmp_path / 'v1'
    w = BagWriter(bag, store=v1)
    w.add_topic('ball/state', 'pp_msgs/msg/BallState', [qos_from_profile(STREAM_QOS)])
    w.add_topic('ball/prediction', 'pp_msgs/msg/PredictedTrajectory',
                [qos_from_profile(STREAM_QOS)])
    w.write('ball/state', T0_NS, serialize_message(_state(1, 100.0, (1.0, 0.0, 0.3))))
    w.write('ball/prediction', T0_NS + 1000, b'\x00\x01\x00\x00' + bytes(60))
    w.close()
    res = info(bag)                    # info reads no message: it names the topic
    assert res['topics']['ball/state']['type_problem'] is None
    problem = res['topics']['ball/prediction']['type_problem']
    assert 'another definition of pp_msgs/msg/PredictedTrajectory' in problem
    assert info(session['bag'])['topics']['ball/prediction']['type_problem'] is None
    with pytest.raises(BagError, match='ball/prediction was recorded with another definition'):
        export(bag, tmp_path / 'v1.csv')
    for argv in (['export', str(bag), '--out', str(tmp_path / 'v1b.csv')],
                 ['play', str(bag)]):
        assert _cli(['bag'] + argv) == 2, argv
        err = capsys.readouterr().err
        assert 'contract version' in err and len(err.strip().splitlines()) == 1, err
    # the topics of the installed definition still play and export
    with open_bag(bag) as b:
        b.check_types(['ball/state'])
