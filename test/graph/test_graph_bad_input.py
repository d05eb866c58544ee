"""Bad input never poisons the fusion and predictor nodes: real node processes
over Fast DDS, a probe that sends one bad message and then good ones, which must be fused
or predicted again; the node logs a warning naming the kind of bad input with its count."""

import subprocess

import numpy as np
import pytest
from rclpy.qos import QoSProfile

from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_common.domains import ensure_private_domain
from pp_common.config import config_path
from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallDetection, BallState, PredictedTrajectory
from pp_common.trajectory_io import read_trajectories
from pp_sim.dataset import GeneratorConfig, generate
from pp_vision.rig import load_rig

FAR_FUTURE = 2 ** 31 - 1            #: [s] the largest header.stamp.sec
PERIOD = 1.0 / 169.0
DEEP = QoSProfile(depth=1000)


def flight(t):
    """A drag-free incoming ball at times t (N,) [s] from its start."""
    t = np.asarray(t, dtype=float)[:, None]
    return np.array([2.6, 0.2, 0.3]) + np.array([-5.0, -0.3, 0.8]) * t \
        + 0.5 * np.array([0.0, 0.0, -9.81]) * t * t


def detections(rig, stamp, p):
    """The BallDetection of each camera of ``rig`` seeing the ball at ``p`` at ``stamp``."""
    out = []
    for cam in rig.cameras.values():
        msg = BallDetection(found=bool(cam.in_view(p[None])[0]))
        msg.header.stamp = to_time(stamp)
        msg.header.frame_id = cam.frame_id
        if msg.found:
            msg.u, msg.v = map(float, cam.project(p[None])[0])
        out.append(msg)
    return out


def test_fusion_resumes_after_a_far_future_stamp(tmp_path):
    rig = load_rig(config_path('rigs/paper000.yaml')).scaled(0.5)     # as in vision.yaml
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('fusion', 'pp_vision.fusion_node',
                         params_files=[str(config_path('vision.yaml'))]))
        g.subscribe(BallState, 'ball/state', qos=DEEP)
        pub = g.publisher(BallDetection, 'ball/detections', qos=DEEP)
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'fusion subscribed')
        g.wait_for_publishers('ball/state')

        def publish(k):                 # warm-up frames before 100 s, on the same clock
            for m in detections(rig, 99.0 + k * PERIOD, flight([k * PERIOD])[0]):
                pub.publish(m)
        g.warm_up(publish, lambda: bool(g.received['ball/state']), 'warm-up state')
        g.received['ball/state'].clear()

        t = 100.0 + np.arange(60) * PERIOD
        p = flight(t - t[0])
        for k in range(20):
            for m in detections(rig, t[k], p[k]):
                pub.publish(m)
        g.wait_for_messages('ball/state', 20)
        bad = detections(rig, t[20], p[20])[0]          # one camera, the largest stamp
        bad.header.stamp.sec, bad.header.stamp.nanosec = FAR_FUTURE, 0
        pub.publish(bad)
        for k in range(20, 60):
            for m in detections(rig, t[k], p[k]):
                pub.publish(m)
            g.spin_once(0.0)
        # every instant after the bad stamp is fused again (the bad camera's next frame
        # may come after its instant was fused from the other two: late, not lost)
        states = g.wait_for_messages('ball/state', 60)
        got = {round(from_time(s.header.stamp), 6): s for s in states}
        assert all(round(tk, 6) in got for tk in t[21:]), sorted(got)
        for tk, pk in zip(t, p):
            s = got[round(tk, 6)]
            assert np.linalg.norm([s.position.x - pk[0], s.position.y - pk[1],
                                   s.position.z - pk[2]]) < 1e-3
        assert {s.trajectory_id for s in states} == {states[0].trajectory_id}
        assert g.stop() == {'fusion': 0}
    log = (tmp_path / 'fusion.log').read_text()
    assert 'off_clock: 1 so far' in log, log[-3000:]


def predicted_states(traj, traj_id, t0=100.0):
    for t, p in zip(traj.t, traj.p):
        msg = BallState(trajectory_id=traj_id)
        msg.header.stamp = to_time(t0 + t)
        msg.header.frame_id = 'table'
        msg.position.x, msg.position.y, msg.position.z = map(float, p)
        yield msg


def test_predictor_resumes_after_a_far_future_state_and_refuses_impossible_ones(tmp_path):
    path = tmp_path / 'flights.csv'
    generate(GeneratorConfig(n=4, seed=2101), path)
    traj = read_trajectories(path)[0]
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('predictor', 'pp_predict.predictor_node',
                         parameters={'predictor': 'physics/ekf', 'observations': 10}))
        g.subscribe(PredictedTrajectory, 'ball/prediction', qos=DEEP)
        pub = g.publisher(BallState, 'ball/state', qos=DEEP)
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'predictor subscribed')
        g.wait_for_publishers('ball/prediction')

        def publish(k):
            for m in list(predicted_states(traj, 1000 + k))[:12]:
                pub.publish(m)
        g.warm_up(publish, lambda: any(p.trajectory_id >= 1000
                                       for p in g.received['ball/prediction']),
                  'warm-up prediction')
        preds = g.received['ball/prediction']
        preds.clear()

        def far_future(traj_id):
            m = BallState(trajectory_id=traj_id)
            m.header.stamp.sec = FAR_FUTURE
            m.position.x, m.position.y, m.position.z = 2.0, 0.0, 0.3
            return m

        # flight 0: one far-future state in the middle
        msgs = list(predicted_states(traj, 0))[:30]
        for m in msgs[:15]:
            pub.publish(m)
        pub.publish(far_future(0))
        for m in msgs[15:]:
            pub.publish(m)
        # flight 1 starts with a far-future state, then the good flight
        pub.publish(far_future(1))
        for m in list(predicted_states(traj, 1, t0=200.0))[:20]:
            pub.publish(m)
        # impossible states: 1e300 m, z = -5 m, a ball standing still in the air
        for traj_id, position in ((2, (1e300, 0.0, 0.3)), (3, (1.0, 0.0, -5.0))):
            for k in range(12):
                m = BallState(trajectory_id=traj_id)
                m.header.stamp = to_time(300.0 + k * PERIOD)
                m.position.x, m.position.y, m.position.z = position
                pub.publish(m)
        for k in range(12):
            m = BallState(trajectory_id=4)
            m.header.stamp = to_time(300.0 + k * PERIOD)
            m.position.x, m.position.y, m.position.z = 1.0, 0.0, 0.5
            pub.publish(m)
        # and a good flight after them
        for m in list(predicted_states(traj, 5, t0=400.0))[:12]:
            pub.publish(m)
        g.wait_for(lambda: sum(p.trajectory_id == 5 for p in preds) >= 3,
                   'predictions of the last flight')
        by_id = {}
        for p in preds:
            by_id.setdefault(p.trajectory_id, []).append(p)
        # flight 0 predicted from its 10th state on, through and after the bad one
        assert [p.observations_used for p in by_id[0]] == list(range(10, 31))
        assert from_time(by_id[0][-1].header.stamp) == from_time(msgs[-1].header.stamp)
        # flight 1: the far-future state costs nothing (refused, then the flight restarts)
        assert [p.observations_used for p in by_id[1]] == list(range(10, 21))
        assert not {2, 3, 4} & set(by_id)
        assert g.stop() == {'predictor': 0}
    log = (tmp_path / 'predictor.log').read_text()
    for kind in ('stamp_jump', 'flight_restart', 'out_of_envelope', 'standing_still'):
        assert f'({kind}: ' in log, (kind, log[-3000:])


@pytest.mark.parametrize('node, module, params_file, parameters, name', [
    ('fusion', 'pp_vision.fusion_node', 'vision.yaml', {'max_stamp_jump': 0.5},
     'max_stamp_jump'),
    ('fusion', 'pp_vision.fusion_node', 'vision.yaml', {'envelope.x_min': -1.0,
                                                        'envelope.z_max': 0.6}, None),
    ('predictor', 'pp_predict.predictor_node', 'predict.yaml', {'envelope.max_speed': 0.5},
     'max_speed'),
])
def test_bad_limits_stop_the_node_with_one_line(node, module, params_file, parameters, name):
    ensure_private_domain()
    spec = NodeSpec(node, module, params_files=[str(config_path(params_file))],
                    parameters=parameters)
    if name is None:                            # in range: the node starts (and is stopped)
        with pytest.raises(subprocess.TimeoutExpired):
            subprocess.run(spec.command(), capture_output=True, text=True, timeout=5)
        return
    res = subprocess.run(spec.command(), capture_output=True, text=True, timeout=60)
    out = res.stdout + res.stderr
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(lines) == 1, out
    assert name in lines[0] and 'FATAL' in lines[0], lines
