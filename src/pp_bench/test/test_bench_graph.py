"""`pp bench graph`: the figures of a replay (latency from the exposure stamp, each node's
own time, losses) on known times, and a short replay of synthetic detections through the
real fusion, predictor and planner processes."""

import math

import numpy as np
import pytest
from types import SimpleNamespace

from pp_bench.graph import (figures, format_graph, rendered_frames, run_row,
                            synthetic_detections)
from pp_common.config import config_path
from pp_common.stamps import time_from_ns
from pp_msgs.msg import BallDetection, BallState, PredictedTrajectory, StrikeGoal

MS = 1_000_000


def _stamped(msg, ns, **fields):
    msg.header.stamp = time_from_ns(ns)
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


def test_rendered_frames_are_every_cameras_frames_at_one_instant():
    rig = config_path('rigs/paper000.yaml')
    frames = rendered_frames(rig, n_balls=1)
    by_cam = {}
    for ns, cam, msg in frames:
        by_cam.setdefault(cam, []).append(ns)
        assert msg.encoding == 'bayer_rggb8' and (msg.width, msg.height) == (640, 512)
        assert len(msg.data) == 640 * 512 and msg.header.frame_id == f'{cam}_optical'
    assert set(by_cam) == {'cam_left', 'cam_right', 'cam_aux'}
    stamps = by_cam['cam_left']
    assert all(by_cam[c] == stamps for c in by_cam)        # one exposure instant each
    assert len(stamps) > 100
    assert np.allclose(np.diff(stamps) * 1e-9, 1.0 / 169.0, atol=2e-9)


def test_an_images_row_through_the_detector_nodes(tmp_path):
    rig = config_path('rigs/paper000.yaml')
    frames = rendered_frames(rig, n_balls=1)
    r = run_row([], rig, tmp_path, frames=frames)
    assert r['exit_codes'] == {'cam_left_detector': 0, 'cam_right_detector': 0,
                               'cam_aux_detector': 0, 'fusion': 0, 'predictor': 0,
                               'planner': 0}, r['exit_codes']
    assert r['detections_sent'] == len(frames)
    # the frames detected (a detection each, found or not; a detector behind its keep-last
    # queue loses frames: the benchmark's figure, not this test's) and the ball fused
    assert r['messages']['detection'] >= 0.5 * len(frames), r['messages']
    assert r['lost']['ball/detections'] == len(frames) - r['messages']['detection']
    assert r['instants_expected'] > 50 and r['messages']['state'] > 50, r
    for stage in ('detection', 'state', 'prediction'):
        v = r['latency_ms'][stage]
        assert v['n'] > 50 and 0.0 < v['p50'] <= v['p99'] < 5000.0, (stage, v)
    assert r['node_ms']['detector']['n'] > 100 and r['cpu']['detector'] > 0.0
    text = format_graph({'rows': {'images_169': r}})
    assert '| images_169 | exposure -> detection |' in text and '| detector |' in text
