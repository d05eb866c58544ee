"""The end-to-end benchmark's arithmetic on hand-made arrivals (no graph)."""

import math

import numpy as np
import pytest

from pp_bench.e2e import cpu_shares, _lost_states, stats_ms, format_e2e, hops, TimedProbe
from pp_common.stamps import to_time
from pp_msgs.msg import BallDetection, BallState, PredictedTrajectory, StrikeGoal


def _stamped(msg, t, frame_id=''):
    msg.header.stamp = to_time(t)
    msg.header.frame_id = frame_id
    return msg


def _probe():
    """A TimedProbe without a node: world time 1.000 s reached at steady 10.0 s, one
    instant seen by two cameras (arrivals 10.002 and 10.004), fused at 10.006, predicted
    at 10.009, a goal at 10.012; a second instant seen by two cameras but never fused."""
    p = TimedProbe.__new__(TimedProbe)
    p.clock_world = [0.998, 1.000, 1.002, 1.0059]
    p.clock_wall = [9.998, 10.000, 10.002, 10.0059]
    p.verdicts = []
    p.got = {'detection': [(10.002, _stamped(BallDetection(found=True), 1.0, 'a')),
                           (10.004, _stamped(BallDetection(found=True), 1.0, 'b')),
                           (10.005, _stamped(BallDetection(found=False), 1.0, 'c')),
                           (10.008, _stamped(BallDetection(found=True), 1.0059, 'a')),
                           (10.009, _stamped(BallDetection(found=True), 1.0059, 'b'))],
             'state': [(10.006, _stamped(BallState(), 1.0))],
             'prediction': [(10.009, _stamped(PredictedTrajectory(), 1.0))],
             'goal': [(10.012, _stamped(StrikeGoal(status=StrikeGoal.STATUS_OK), 1.0)),
                      (10.013, _stamped(StrikeGoal(status=StrikeGoal.STATUS_CANCELLED),
                                        1.0))]}
    return p


def test_latency_from_the_time_world_time_reached_the_exposure_stamp():
    p = _probe()
    assert p.reached(1.0) == pytest.approx(10.0)
    assert p.reached(1.001) == pytest.approx(10.002)     # the first clock at or past it
    assert math.isnan(p.reached(2.0))                     # never reached
    det = p.latencies('detection')                        # found ones only
    assert det == pytest.approx([0.002, 0.004, 0.0021, 0.0031])
    assert p.latencies('goal') == pytest.approx([0.012])  # OK goals only


def test_hops_and_lost_states():
    p = _probe()
    h = hops(p)
    assert h['detection->state'] == pytest.approx([0.002])    # after the last detection
    assert h['state->prediction'] == pytest.approx([0.003])
    assert h['prediction->goal'] == pytest.approx([0.003])
    assert _lost_states(p, 2) == {'expected': 2, 'fused': 1, 'lost': 1}
    s = stats_ms(np.array([0.001, 0.002, 0.003]))
    assert s['p50'] == pytest.approx(2.0) and s['max'] == pytest.approx(3.0) and s['n'] == 3
    assert math.isnan(stats_ms(np.array([]))['p99'])


def test_the_table_names_every_stage_and_path():
    stage = {'p50': 1.0, 'p99': 2.0, 'max': 3.0, 'n': 4}
    r = {'latency_ms': {s: stage for s in ('detection', 'state', 'prediction', 'goal')},
         'hops_ms': {'detection->state': stage}, 'balls': 2, 'returned_rate': 0.5,
         'lost_states': 0, 'states': {'expected': 10}, 'real_time_factor': 0.3,
         'topics': {'ball/detections': {'published': 5, 'received': 5}},
         'cpu_percent': {'fusion': 12.0, 'sim': 40.0, 'cam_left': 60.0}}
    r['cpu_share'] = cpu_shares(r['cpu_percent'], {
        'fusion': 'pp_vision.fusion_node', 'sim': 'pp_sim.sim_node',
        'cam_left': 'pp_sim.camera_node'})
    assert r['cpu_share'] == {'simulator_percent': 100.0, 'graph_percent': 12.0,
                              'simulator_fraction': 100.0 / 112.0}
    text = format_e2e({'paths': {'in_camera': r}})
    assert '| in_camera | exposure -> goal | 1.00 | 2.00 | 3.00 | 4 |' in text
    assert '| in_camera | 2 | 50 % | 0 / 10 | 0.30 | 5 / 5 |' in text
    assert '| in_camera | fusion | 12 |' in text
    assert '| in_camera | 100 | 12 | 89 % |' in text
