"""`pp bench graph`: the figures of a replay (latency from the exposure stamp, each node's
own time, losses) on known times, and a short replay of synthetic detections through the
real fusion, predictor and planner processes."""

import math

import pytest
from types import SimpleNamespace

from pp_bench.graph import figures, format_graph, run_row, synthetic_detections
from pp_common.config import config_path
from pp_msgs.msg import BallDetection, BallState, PredictedTrajectory, StrikeGoal

MS = 1_000_000


def _stamped(msg, ns, **fields):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    for k, v in fields.items():
        setattr(msg, k, v)
    return msg


def test_figures_on_known_times():
    t = 5_000 * MS                                   # an exposure instant [ns]
    got = {'detection': [], 'state': [], 'prediction': [], 'goal': []}
    for cam, rx in (('a', t + 1 * MS), ('b', t + 2 * MS), ('c', t + 3 * MS)):
        got['detection'].append((rx, t, _stamped(BallDetection(found=True), t)))
        got['detection'][-1][2].header.frame_id = cam
    # an instant two cameras saw, never fused: lost
    for cam in ('a', 'b'):
        d = _stamped(BallDetection(found=True), t + 6 * MS)
        d.header.frame_id = cam
        got['detection'].append((t + 7 * MS, t + 6 * MS, d))
    got['state'].append((t + 5 * MS, t + 4 * MS, _stamped(BallState(), t)))
    got['prediction'].append((t + 9 * MS, t + 8 * MS, _stamped(PredictedTrajectory(), t)))
    got['goal'].append((t + 12 * MS, t + 11 * MS,
                        _stamped(StrikeGoal(status=StrikeGoal.STATUS_OK), t)))
    got['goal'].append((t + 13 * MS, t + 12 * MS,
                        _stamped(StrikeGoal(status=StrikeGoal.STATUS_CANCELLED), t)))
    f = figures(SimpleNamespace(got=got), sent=6)
    assert math.isclose(f['latency_ms']['state']['p50'], 5.0)
    assert math.isclose(f['latency_ms']['prediction']['max'], 9.0)
    assert f['latency_ms']['goal']['n'] == 1
    assert math.isclose(f['latency_ms']['goal']['p99'], 12.0)
    # fusion: published 1 ms after the last camera's detection arrived; the predictor 3 ms
    # after the state; the planner 2 ms after the prediction
    assert math.isclose(f['node_ms']['fusion']['p50'], 1.0)
    assert math.isclose(f['node_ms']['predictor']['p50'], 3.0)
    assert math.isclose(f['node_ms']['planner']['p50'], 2.0)
    assert f['lost'] == {'ball/detections': 1, 'ball/state': 1}
    assert f['instants_expected'] == 2 and f['goals_ok'] == 1


#: every node of the row on rclpy's SingleThreadedExecutor (the row's default: events)
SINGLE = ['fusion.executor=single', 'predictor.executor=single', 'planner.executor=single']


@pytest.mark.parametrize('sets', [[], SINGLE], ids=['events', 'single'])
def test_a_short_replay_through_the_graph(tmp_path, sets):
    rig = config_path('rigs/paper000.yaml')
    dets = synthetic_detections(rig, n_balls=2)
    assert {m.header.frame_id for m in dets} == {'cam_left_optical', 'cam_right_optical',
                                                 'cam_aux_optical'}
    r = run_row(dets, rig, tmp_path, sets)
    assert r['exit_codes'] == {'fusion': 0, 'predictor': 0, 'planner': 0}
    assert r['detections_sent'] == len(dets)
    # every instant two cameras saw was fused (the lost states are the graph's losses)
    assert r['instants_expected'] > 100
    assert r['messages']['state'] >= 0.9 * r['instants_expected'], r
    # the states carry their detections' wall-clock stamps to the nanosecond (as a double
    # a quarter of them came back 0.1-0.6 us off and matched no instant)
    assert r['lost']['ball/state'] <= 0.05 * r['instants_expected'], r['lost']
    for stage in ('state', 'prediction'):
        v = r['latency_ms'][stage]
        assert v['n'] > 50 and 0.0 < v['p50'] <= v['p99'] <= v['max'] < 5000.0, (stage, v)
    assert math.isfinite(r['node_ms']['fusion']['p50']) and r['cpu']['fusion'] > 0.0
    assert r['cpu']['bench'] > 0.0 and r['predictor_compute_ms']['n'] > 50
    assert r['goals_ok'] >= 1, r
    # the nodes' timers ran: the fusion's periodic report (every 5 s) is in its log
    assert 'received ' in (tmp_path / 'fusion.log').read_text()
    text = format_graph({'rows': {'detections_169': r}})
    assert '| detections_169 | exposure -> state |' in text and '| fusion |' in text
