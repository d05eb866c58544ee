"""The graph in the ecosystem's standard interfaces, read by plain subscribers over DDS: the
rig node's /tf_static and CameraInfo against the rig file, a simulated camera's CameraInfo,
the racket frame of a goal on /tf, and each node's diagnostics."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo
from tf2_msgs.msg import TFMessage

from pp_bringup.graph_harness import GraphHarness
from pp_bringup.processes import NodeSpec
from pp_common.config import find_config_file
from pp_common.stamps import from_time, to_time
from pp_common.tf_msgs import transform_from_msg
from pp_msgs.msg import BallDetection, BallState, StrikeGoal
from pp_vision.camera import quaternion_to_rotation
from pp_vision.rig import load_rig

#: tf2_msgs/msg/TFMessage's type hash in ROS 2 Jazzy (the official tf2_msgs build's;
#: tf2 listeners and RViz match topics by it)
TF_MESSAGE_RIHS01 = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RIG = 'rigs/paper000.yaml'
BASE_POSE = [-0.3, 0.05, 0.1, 0.0, 0.0, 0.0, 1.0]


def _hash_string(h) -> str:
    """A TopicEndpointInfo's topic_type_hash as `RIHS01_<hex>`."""
    text = str(h)
    if text.startswith('RIHS01_'):
        return text
    value = getattr(h, 'value', None)
    return f'RIHS01_{bytes(value).hex()}' if value is not None else text


def _check_info(info: CameraInfo, cam):
    assert info.header.frame_id == cam.frame_id
    assert (info.width, info.height) == (cam.width, cam.height)
    np.testing.assert_allclose(np.reshape(info.k, (3, 3)), cam.K, rtol=0, atol=1e-9)
    assert info.distortion_model == 'plumb_bob'
    np.testing.assert_allclose(info.d, cam.dist, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.reshape(info.r, (3, 3)), np.eye(3), atol=0)
    p = np.reshape(info.p, (3, 4))
    np.testing.assert_allclose(p[:, :3], cam.K, atol=1e-9)
    assert not p[:, 3].any()


def test_rig_node_tf_static_and_camera_info_match_the_rig(tmp_path):
    rig = load_rig(find_config_file(RIG))
    with GraphHarness(tmp_path) as g:
        g.subscribe(TFMessage, '/tf_static', qos=LATCHED)
        for name in rig.names:
            g.subscribe(CameraInfo, f'{name}/camera_info', qos=LATCHED)
        g.start(NodeSpec('rig', 'pp_vision.rig_node', parameters={
            'rig': RIG, 'base.frame_id': 'robot_base', 'base.pose': BASE_POSE}))
        [tf] = g.wait_for_messages('/tf_static', 1)
        # a plain subscriber that joins late still gets the latched tree
        late = g.received.setdefault('late', [])
        g.node.create_subscription(TFMessage, '/tf_static', late.append, LATCHED)
        g.wait_for(lambda: late, 'the latched /tf_static for a late subscriber')
        infos = {n: g.wait_for_messages(f'{n}/camera_info', 1)[0] for n in rig.names}
        [pub] = g.node.get_publishers_info_by_topic('/tf_static')
        assert _hash_string(pub.topic_type_hash) == TF_MESSAGE_RIHS01

    by_child = {t.child_frame_id: transform_from_msg(t) for t in tf.transforms}
    assert set(by_child) == {cam.frame_id for cam in rig.cameras.values()} | {'robot_base'}
    for name, cam in rig.cameras.items():
        t = by_child[cam.frame_id]
        assert t.parent == 'table'
        np.testing.assert_allclose(t.translation, cam.center, atol=1e-9)
        R = quaternion_to_rotation(t.rotation_xyzw)
        np.testing.assert_allclose(R, cam.R_table_from_cam, atol=1e-9)
        # the optical frame looks where the camera looks: its z axis, table frame
        np.testing.assert_allclose(R[:, 2], cam.R_table_from_cam[:, 2], atol=1e-9)
        _check_info(infos[name], cam)
    base = by_child['robot_base']
    assert base.parent == 'table' and base.translation == tuple(BASE_POSE[:3])
    assert base.rotation_xyzw == (0.0, 0.0, 0.0, 1.0)


def test_simulated_camera_publishes_the_camera_info_of_its_images(tmp_path):
    rig = load_rig(find_config_file(RIG))
    cam = rig.scaled(0.5)['cam_left']
    with GraphHarness(tmp_path) as g:
        g.subscribe(CameraInfo, 'cam_left/camera_info', qos=LATCHED)
        g.start(NodeSpec('cam_left', 'pp_sim.camera_node', parameters={
            'camera': 'cam_left', 'rig': RIG, 'scale': 0.5, 'use_sim_time': True}))
        [info] = g.wait_for_messages('cam_left/camera_info', 1)
    _check_info(info, cam)
    assert (info.width, info.height) == (640, 512)


def _goal(status, hit_time, position, quaternion):
    msg = StrikeGoal(trajectory_id=3, goal_id=1, planner='probe', status=status,
                     strike_valid=True)
    msg.header.frame_id = 'table'
    msg.header.stamp = to_time(hit_time - 0.3)
    msg.hit_time = to_time(hit_time)
    p, o = msg.racket_pose.position, msg.racket_pose.orientation
    p.x, p.y, p.z = position
    o.x, o.y, o.z, o.w = quaternion
    return msg


def test_racket_goal_frame_on_tf_at_the_hit_time(tmp_path):
    q = (0.0, math.sin(0.2), 0.0, math.cos(0.2))
    with GraphHarness(tmp_path) as g:
        g.subscribe(TFMessage, '/tf')
        pub = g.publisher(StrikeGoal, 'strike_goal')
        g.start(NodeSpec('viz', 'pp_viz.viz_node'))
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'viz subscribed strike_goal')
        g.wait_for_publishers('/tf')
        pub.publish(_goal(StrikeGoal.STATUS_REJECTED_LIMITS, 12.0, (0.1, 0.0, 0.2), q))
        pub.publish(_goal(StrikeGoal.STATUS_OK, 12.5, (0.35, -0.1, 0.25), q))
        [tf] = g.wait_for_messages('/tf', 1)
    [t] = tf.transforms
    assert (t.header.frame_id, t.child_frame_id) == ('table', 'racket_goal')
    assert from_time(t.header.stamp) == pytest.approx(12.5)       # the OK goal's hit time
    got = transform_from_msg(t)
    np.testing.assert_allclose(got.translation, (0.35, -0.1, 0.25))
    np.testing.assert_allclose(got.rotation_xyzw, q, atol=1e-12)


def _statuses(arrays):
    return {s.name: s for a in arrays for s in a.status}


def test_every_node_kind_publishes_its_diagnostics(tmp_path):
    """Each node of the graph (one of each kind the demo runs, the bag recorder and the goal
    guard) says once a second what it did: its counters and their rates, faults, latency."""
    specs = [NodeSpec('rig', 'pp_vision.rig_node', parameters={'rig': RIG}),
             NodeSpec('fusion', 'pp_vision.fusion_node', parameters={'rig': RIG}),
             NodeSpec('detector', 'pp_vision.detector_node'),
             NodeSpec('predictor', 'pp_predict.predictor_node'),
             NodeSpec('planner', 'pp_racket.planner_node',
                      parameters={'identification.enabled': True}),
             NodeSpec('viz', 'pp_viz.viz_node'),
             NodeSpec('sim', 'pp_sim.sim_node', parameters={'publish_clock': False}),
             NodeSpec('cam_right', 'pp_sim.camera_node', parameters={
                 'camera': 'cam_right', 'rig': RIG, 'scale': 0.5, 'use_sim_time': True}),
             NodeSpec('recorder', 'pp_bag.recorder_node',
                      parameters={'output': str(tmp_path / 'bag')}),
             NodeSpec('guard', 'pp_racket.guard_node')]
    wanted = {'/rig', '/fusion', '/detector', '/predictor', '/planner', '/viz', '/sim',
              '/cam_right: camera', '/recorder', '/guard'}
    with GraphHarness(tmp_path) as g:
        arrays = g.received.setdefault('diagnostics', [])
        g.subscribe(DiagnosticArray, 'diagnostics')
        for spec in specs:
            g.start(spec)
        # two statuses of each: the second has the counters' rates
        g.wait_for(lambda: all(sum(s.name == w for a in arrays for s in a.status) >= 2
                               for w in wanted),
                   f'two diagnostics from each of {sorted(wanted)}', timeout=90.0)
        # the planner's racket identification is still its own status beside the node's
        # (every report period of the planner)
        g.wait_for(lambda: 'planner: racket identification' in _statuses(arrays),
                   "the planner's racket identification status", timeout=30.0)
    seen = _statuses(arrays)
    for name in wanted:
        values = {kv.key: kv.value for kv in seen[name].values}
        assert values['faults'] == '0', (name, values)
        assert seen[name].level in (b'\x00', b'\x01'), (name, seen[name].message)
    keys = {name: {kv.key for kv in seen[name].values} for name in wanted}
    assert {'detections', 'detections_rate_hz', 'states', 'state_age_latency_ms'} \
        <= keys['/fusion']
    assert {'frames', 'frames_rate_hz', 'detect_latency_ms'} <= keys['/detector']
    assert {'states', 'predictions', 'predict_latency_ms', 'predictor'} <= keys['/predictor']
    assert {'plan_latency_ms', 'planner', 'racket'} <= keys['/planner']
    assert {'frames', 'visible', 'resolution'} <= keys['/cam_right: camera']
    assert {'world_time', 'world_time_rate_hz', 'balls'} <= keys['/sim']
    assert {'received', 'topics'} <= keys['/recorder']
    assert {'received', 'forwarded', 'authenticated'} <= keys['/guard']


def _detections(rig, point, stamp):
    """One instant's BallDetection of each camera of ``rig`` seeing ``point``."""
    out = []
    for cam in rig.cameras.values():
        u, v = cam.project(np.asarray([point], dtype=float))[0]
        msg = BallDetection(found=True, u=float(u), v=float(v), radius=5.0, score=1.0)
        msg.header.frame_id = cam.frame_id
        msg.header.stamp = to_time(stamp)
        out.append(msg)
    return out


def test_fusion_takes_the_intrinsics_from_camera_info(tmp_path):
    """Fusion with `camera_info` true triangulates with the CameraInfo the rig node
    publishes (the half-resolution cameras), not the full-resolution rig file; before the
    infos come, nothing is fused and the wait is counted."""
    rig = load_rig(find_config_file(RIG))
    half = rig.scaled(0.5)
    point = (1.2, 0.15, 0.3)
    with GraphHarness(tmp_path) as g:
        states = g.received.setdefault('ball/state', [])
        diags = g.received.setdefault('diagnostics', [])
        g.subscribe(BallState, 'ball/state')
        g.subscribe(DiagnosticArray, 'diagnostics')
        pub = g.publisher(BallDetection, 'ball/detections')
        g.start(NodeSpec('fusion', 'pp_vision.fusion_node', parameters={
            'rig': RIG, 'camera_info': True}))
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'fusion subscribed')
        stamp = [10.0]

        def publish(_k=0):
            stamp[0] += 0.01
            for msg in _detections(half, point, stamp[0]):
                pub.publish(msg)

        def waited():
            for a in diags:
                for s in a.status:
                    if s.name == '/fusion' and any(
                            kv.key == 'faults.no_camera_info' and int(kv.value) > 0
                            for kv in s.values):
                        return True
            return False
        g.wait_for(lambda: publish() or waited(), 'fusion counting no_camera_info',
                   timeout=30.0)
        assert not states
        g.start(NodeSpec('rig', 'pp_vision.rig_node', parameters={
            'rig': RIG, 'rig_scale': 0.5}))
        g.warm_up(publish, lambda: bool(states), 'fused state')
        publish()
        g.wait_for(lambda: from_time(states[-1].header.stamp) >= stamp[0] - 1e-9,
                   'the last instant fused')
    s = states[-1]
    np.testing.assert_allclose((s.position.x, s.position.y, s.position.z), point, atol=1e-4)
