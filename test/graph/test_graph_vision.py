"""Simulated camera processes (renderer + detector core) feed the fusion node over DDS; the
fused ball states match the simulator's truth."""

import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy

from pp_common.config import config_path
from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_msgs.msg import BallDetection, BallState, RefereeResult
from pp_common.stamps import from_time

CAMERAS = ('cam_left', 'cam_right', 'cam_aux')
DEEP = QoSProfile(depth=5000)
DEEP_SENSOR = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)


def test_cameras_and_fusion_track_the_true_ball(tmp_path):
    with GraphHarness(tmp_path) as g:
        g.subscribe(BallState, 'ball/truth', qos=DEEP)
        g.subscribe(BallState, 'ball/state', qos=DEEP)
        g.subscribe(BallDetection, 'ball/detections', qos=DEEP_SENSOR)
        g.subscribe(RefereeResult, 'referee/result')
        for i, cam in enumerate(CAMERAS):
            g.start(NodeSpec(cam, 'pp_sim.camera_node', parameters={'camera': cam, 'seed': i},
                             params_files=[str(config_path('sim_cameras.yaml'))]))
        g.start(NodeSpec('fusion', 'pp_vision.fusion_node',
                         params_files=[str(config_path('vision.yaml'))]))
        g.wait_for_subscribers('ball/truth_batch', len(CAMERAS), timeout=60)
        g.wait_for_subscribers('ball/truth', 1, timeout=60)
        g.wait_for_subscribers('ball/detections', 2, timeout=60)
        # the world's clock runs for a while before the serve: empty frames flow from
        # every camera, so the whole graph has matched before the ball flies
        # in lockstep with the cameras (a camera process starved on a loaded machine holds
        # the world back instead of rendering frames the truth has not reached)
        g.start(NodeSpec('sim', 'pp_sim.sim_node', parameters={
            'seed': 5, 'n_balls': 1, 'first_serve': 3.0, 'rate': 0.5,
            'max_camera_lag': 0.02, 'cameras': len(CAMERAS)}))
        g.wait_for(lambda: {d.header.frame_id for d in g.received['ball/detections']} ==
                   {f'{c}_optical' for c in CAMERAS}, 'frames from every camera', timeout=60)
        assert not g.received['ball/truth'], 'the ball flew before the graph was connected'
        g.wait_for_messages('referee/result', 1, timeout=90)
        t_end = from_time(g.received['ball/truth'][-1].header.stamp)

        def caught_up():
            last = {}
            for d in g.received['ball/detections']:
                last[d.header.frame_id] = from_time(d.header.stamp)
            return len(last) == len(CAMERAS) and min(last.values()) >= t_end
        g.wait_for(caught_up, 'every camera past the end of the flight', timeout=60)
        truth = list(g.received['ball/truth'])
        fused = list(g.received['ball/state'])
        dets = list(g.received['ball/detections'])
        codes = g.stop()
    assert set(codes.values()) == {0}, codes
    assert {d.header.frame_id for d in dets} == {f'{c}_optical' for c in CAMERAS}
    # the probe's best-effort copy of the detections may miss some under load; the fusion
    # node is the consumer checked below
    found = {d.header.frame_id for d in dets if d.found}
    assert found == {f'{c}_optical' for c in CAMERAS}
    tt = np.array([from_time(m.header.stamp) for m in truth])
    tp = np.array([[m.position.x, m.position.y, m.position.z] for m in truth])
    ft = np.array([from_time(m.header.stamp) for m in fused])
    fp = np.array([[m.position.x, m.position.y, m.position.z] for m in fused])
    inside = (ft > tt[0]) & (ft < tt[-1])
    assert inside.sum() > 50, f'{inside.sum()} fused states during the flight'
    ref = np.stack([np.interp(ft[inside], tt, tp[:, k]) for k in range(3)], axis=1)
    err = np.linalg.norm(fp[inside] - ref, axis=1)
    # the cameras render 640x512 (half the calibrated resolution)
    assert np.median(err) < 0.010, np.median(err)
    assert np.percentile(err, 95) < 0.030, np.percentile(err, 95)
    assert {m.trajectory_id for m in fused} == {fused[0].trajectory_id}
    assert all(len(m.cameras) >= 2 for m in fused)
    assert sum(m.velocity_valid for m in fused) > 0.8 * len(fused)
