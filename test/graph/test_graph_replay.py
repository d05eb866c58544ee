"""Record a session, replay its detections into fusion + predictor, compare the runs.

The typical use of the bag tools, every node a real process over Fast DDS:

1. a recorded session: the simulated world (a quarter of real time, 2 balls) seen by the
   rig's simulated cameras, fusion and the predictor (`physics/ekf`), with the recorder
   recording detections, states, predictions and /clock;
2. the session's `ball/detections` and `/clock` replayed by the player (four times as
   fast as recorded) into fresh fusion and predictor processes, with a recorder recording their
   output: with the predictor of the session, states and predictions equal the recorded
   ones; with `physics/paper000`, `compare` reports per-ball differences.
"""

import json
import math
import sys
import time

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from pp_bag.replay import open_bag
from pp_bag.tools import compare, export, info
from pp_bag.writer import BagWriter, qos_from_profile
from pp_bringup.launch import load_graph
from pp_bringup.processes import NodeSpec, ProcessGroup
from pp_bringup.graph_harness import GraphHarness
from pp_common.ros_qos import best_effort, STREAM_QOS
from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallDetection, BallState, PredictedTrajectory, RefereeResult
from pp_common.trajectory_io import read_trajectories

N_BALLS = 2
SESSION_TOPICS = ['ball/detections', 'ball/state', 'ball/prediction', '/clock',
                  'referee/result']
REPLAY_RATE = 4.0


def _recorder(bag, topics):
    return NodeSpec('recorder', 'pp_bag.recorder_node',
                    parameters={'output': str(bag), 'topics': topics,
                                'discovery_period': 0.1})


def _quiet(box, seconds=0.5):
    """A condition true once `box` has not grown for `seconds` (steady clock)."""
    state = {'n': -1, 'since': time.monotonic()}

    def quiet():
        if len(box) != state['n']:
            state['n'], state['since'] = len(box), time.monotonic()
        return time.monotonic() - state['since'] > seconds
    return quiet


def _node(specs, module):
    return next(s for s in specs if s.module == module)


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    """A recorded session bag of the simulated graph, and its graph's node specs."""
    root = tmp_path_factory.mktemp('replay')
    bag = root / 'session'
    specs = load_graph('graphs/demo.yaml', {'sim': {'rate': 0.25, 'n_balls': N_BALLS,
                                                    'seed': 3, 'pause': 0.3,
                                                    'first_serve': 0.3}})
    specs = [s for s in specs if s.module != 'pp_racket.planner_node']
    cameras = [s for s in specs if s.module == 'pp_sim.camera_node']
    with GraphHarness(root / 'session_logs') as g:
        verdicts = []
        stamps = {}
        g.node.create_subscription(RefereeResult, 'referee/result', verdicts.append,
                                   STREAM_QOS)
        g.node.create_subscription(
            BallDetection, 'ball/detections',
            lambda m: stamps.__setitem__(m.header.frame_id, from_time(m.header.stamp)),
            best_effort(1000))
        states = g.subscribe(BallState, 'ball/state', STREAM_QOS) and g.received['ball/state']
        g.start(_recorder(bag, SESSION_TOPICS))
        for spec in specs:
            if spec.module != 'pp_sim.sim_node':
                g.start(spec)
        # fusion, recorder and probe on the detections; predictor, recorder, probe on states
        g.wait_for(lambda: g.node.count_publishers('ball/detections') >= len(cameras),
                   'the cameras', timeout=60.0)
        g.wait_for_subscribers('ball/detections', 3, timeout=60.0)
        g.wait_for_subscribers('ball/state', 3, timeout=60.0)
        g.wait_for_subscribers('ball/prediction', 1, timeout=60.0)
        g.wait_for_subscribers('ball/truth_batch', len(cameras), timeout=60.0)
        g.start(_node(specs, 'pp_sim.sim_node'))
        g.wait_for(lambda: len(verdicts) >= N_BALLS, f'{N_BALLS} referee results',
                   timeout=180.0)
        end = max(from_time(r.header.stamp) for r in verdicts)
        g.wait_for(lambda: len(stamps) == len(cameras) and min(stamps.values()) >= end,
                   'the cameras to catch up', timeout=60.0)
        g.wait_for(_quiet(states), 'fusion to go quiet', timeout=30.0)
        codes = g.stop()
    assert all(c == 0 for c in codes.values()), codes
    return {'bag': bag, 'specs': specs, 'root': root}


def _replay(session, name, predictor):
    """Replay the session's detections into fusion + `predictor`; the output bag."""
    root = session['root']
    out = root / name
    specs = session['specs']
    with GraphHarness(root / f'{name}_logs') as g:
        states = g.subscribe(BallState, 'ball/state', STREAM_QOS) and g.received['ball/state']
        g.start(_recorder(out, ['ball/state', 'ball/prediction']))
        g.start(_node(specs, 'pp_vision.fusion_node'))
        pred = _node(specs, 'pp_predict.predictor_node')
        g.start(NodeSpec(pred.name, pred.module, dict(pred.parameters, predictor=predictor),
                         list(pred.params_files)))
        g.wait_for_subscribers('ball/detections', 1)
        g.wait_for_subscribers('ball/state', 3)
        g.wait_for_subscribers('ball/prediction', 1)
        # the player exits when done: a group of its own, outside the harness's watch
        players = ProcessGroup(root / f'{name}_logs')
        player = players.start(NodeSpec('player', 'pp_bag.player_node', parameters={
            'bag': str(session['bag']), 'rate': REPLAY_RATE,
            'topics': ['ball/detections', '/clock'], 'wait_for': ['ball/detections']}))
        g.wait_for(lambda: player.popen.poll() is not None, 'the player to finish',
                   timeout=120.0)
        assert player.popen.returncode == 0, player.tail()
        g.wait_for(_quiet(states), 'fusion to go quiet', timeout=30.0)
        codes = g.stop()
    assert all(c == 0 for c in codes.values()), codes
    return out, player.tail(5)


def _decoded(bag_path, topic, cls):
    with open_bag(bag_path) as bag:
        return [deserialize_message(raw, cls) for _, _, raw in bag.messages([topic])]


def _by_key(msgs, key):
    return {key(m): m for m in msgs}


def _state_key(m):
    return (m.trajectory_id, m.header.stamp.sec, m.header.stamp.nanosec)


def _pred_key(m):
    return _state_key(m) + (m.observations_used,)


def test_replay_with_the_recorded_predictor_reproduces_the_session(session):
    rec = json.loads((session['bag'] / 'recording.json').read_text())['topics']
    assert rec['/ball/state']['received'] == rec['/ball/state']['written'] > 20
    out, player_log = _replay(session, 'replay_same', 'physics/ekf')
    assert 'published' in player_log
    a_states = _by_key(_decoded(session['bag'], '/ball/state', BallState), _state_key)
    b_states = _by_key(_decoded(out, '/ball/state', BallState), _state_key)
    a_preds = _by_key(_decoded(session['bag'], '/ball/prediction', PredictedTrajectory),
                      _pred_key)
    b_preds = _by_key(_decoded(out, '/ball/prediction', PredictedTrajectory), _pred_key)
    assert len({k[0] for k in a_states}) >= N_BALLS
    # the same instants fused, at the same positions and velocities
    assert set(b_states) == set(a_states)
    for k, a in a_states.items():
        b = b_states[k]
        for f in ('x', 'y', 'z'):
            assert math.isclose(getattr(a.position, f), getattr(b.position, f),
                                abs_tol=1e-12)
            assert math.isclose(getattr(a.velocity, f), getattr(b.velocity, f),
                                abs_tol=1e-9)
        assert list(a.cameras) == list(b.cameras)
    # the same predictions from them (all but the compute time)
    assert set(b_preds) == set(a_preds) and len(a_preds) > 10
    for k, a in a_preds.items():
        b = b_preds[k]
        assert a.strike_valid == b.strike_valid and a.predictor == b.predictor
        for f in ('x', 'y', 'z'):
            assert math.isclose(getattr(a.strike_point, f), getattr(b.strike_point, f),
                                abs_tol=1e-9)
        assert from_time(a.strike_time) == pytest.approx(from_time(b.strike_time), abs=1e-9)
    res = compare(session['bag'], out)
    assert res['per_ball'] and all(r['matched_by'] == 'id' for r in res['per_ball'])
    assert all(s['max'] < 1e-6 for s in res['summary'].values() if s['n'])
    # the session as a trajectory CSV that the evaluation reads
    csv = session['root'] / 'session.csv'
    exported = export(session['bag'], csv)
    assert len(read_trajectories(csv)) == exported['trajectories'] >= N_BALLS
    assert info(out)['topics']['/ball/state']['count'] == len(b_states)


def test_replay_with_another_predictor_is_compared_per_ball(session):
    out, _ = _replay(session, 'replay_paper000', 'physics/paper000')
    res = compare(session['bag'], out)
    assert res['predictor_a'] == ['physics/ekf'] and res['predictor_b'] == ['physics/paper000']
    rows = [r for r in res['per_ball'] if 'k10_mm' in r]
    assert len(rows) >= 1 and all(r['matched_by'] == 'id' for r in rows)
    assert all(math.isfinite(r['k10_mm']) and r['k10_mm'] > 0.0 for r in rows)
    s = res['summary']['k10_mm']
    assert s['n'] == len(rows) and s['mean'] <= s['p95'] <= s['max']


def paced_span(steps: int, period: float) -> float:
    """Seconds that `steps` sleeps of `period` take here now (the machine's pacing)."""
    t0 = time.monotonic()
    for _ in range(steps):
        time.sleep(period)
    return time.monotonic() - t0


def test_pp_bag_play_keeps_the_timing_and_publishes_clock(tmp_path):
    """`pp bag play` (the player in its own process) on a bag written here: every message
    in order with the recorded spacing scaled by the rate, /clock from the bag time."""
    from rosgraph_msgs.msg import Clock
    bag = tmp_path / 'bag'
    w = BagWriter(bag)
    w.add_topic('/ball/state', 'pp_msgs/msg/BallState', [qos_from_profile(STREAM_QOS)])
    t0 = 1_700_000_000_000_000_000
    for k in range(50):                              # 20 ms apart: 0.98 s of bag
        m = BallState(trajectory_id=k)
        m.header.stamp = to_time(10.0 + 0.02 * k)
        w.write('/ball/state', t0 + k * 20_000_000, serialize_message(m))
    w.close()
    with GraphHarness(tmp_path / 'logs') as g:
        arrivals = []
        clocks = []
        # each state timed when the player sent it (its DDS source timestamp): the test
        # process, starved under load, may take them late and in a burst
        g.node.create_subscription(
            BallState, 'ball/state',
            lambda m, info: arrivals.append((info['source_timestamp'] * 1e-9, m)),
            STREAM_QOS)
        g.node.create_subscription(Clock, '/clock', clocks.append, 100)
        code, out = g.run([sys.executable, '-m', 'pp_bag.cli', 'play', str(bag), '--rate',
                           '2', '--clock', '50', '--wait-for', 'ball/state'], 'pp bag play')
        assert code == 0, out
        g.wait_for(lambda: len(arrivals) >= 50, 'all 50 states', timeout=5.0)
    assert '/ball/state: published 50' in out
    assert [m.trajectory_id for _, m in arrivals] == list(range(50))
    # 0.98 s of bag at rate 2: 49 gaps of 10 ms. The player never runs ahead of the bag's
    # timing (a lower bound no load can break); how late it may fall is bounded by this
    # machine's own pacing now, measured as 49 sleeps of 10 ms in this process
    span = arrivals[-1][0] - arrivals[0][0]
    lag = max(0.0, paced_span(49, 0.010) - 0.49)
    assert 0.49 - 0.02 < span < 0.49 + 0.15 + 3.0 * lag, (span, lag)
    gaps = sorted(b[0] - a[0] for a, b in zip(arrivals, arrivals[1:]))
    assert 0.005 < gaps[len(gaps) // 2] < 0.015 + 3.0 * lag / 49, (gaps, lag)   # 10 ms apart
    # /clock at 50 Hz of wall time: ticks 40 ms of bag time apart, within the bag
    ticks = [c.clock.sec * 10**9 + c.clock.nanosec for c in clocks]
    assert len(ticks) >= 15 and ticks == sorted(ticks)
    assert t0 <= ticks[0] and ticks[-1] <= t0 + 980_000_000
    assert all(b - a == 40_000_000 for a, b in zip(ticks, ticks[1:]))
