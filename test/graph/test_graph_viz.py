"""The viz node in its own process: pp topics in over DDS, MarkerArrays out."""

import os
import subprocess
import sys

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import Marker, MarkerArray

from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_common.domains import ensure_private_domain
from pp_common.stamps import to_time
from pp_msgs.msg import BallState, PredictedTrajectory, RefereeResult, StrikeGoal
from pp_physics.racket_pose import matrix_from_quaternion, racket_quaternion

#: the probe keeps every array (the node's publisher is transient local, depth 1)
MARKERS_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
NORMAL = (-0.9, 0.2, 0.35)


def header(msg, stamp):
    msg.header.frame_id = 'table'
    msg.header.stamp = to_time(stamp)
    return msg


def state(tid, stamp, xyz):
    msg = header(BallState(trajectory_id=tid), stamp)
    msg.position.x, msg.position.y, msg.position.z = xyz
    return msg


def prediction(tid, stamp):
    msg = header(PredictedTrajectory(trajectory_id=tid, predictor='probe'), stamp)
    msg.positions = [c for k in range(12) for c in (1.0 - 0.05 * k, 0.01 * k, 0.3 - 0.005 * k)]
    msg.strike_valid = True
    msg.strike_point.x, msg.strike_point.y, msg.strike_point.z = 0.4, 0.12, 0.24
    return msg


def goal(tid, stamp):
    msg = header(StrikeGoal(trajectory_id=tid, goal_id=1, planner='probe',
                            status=StrikeGoal.STATUS_OK, strike_valid=True,
                            predicted_landing_valid=True), stamp)
    o = msg.racket_pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in racket_quaternion(NORMAL))
    p = msg.racket_pose.position
    p.x, p.y, p.z = 0.38, 0.12, 0.24
    msg.target_point.x, msg.target_point.y = 2.1, -0.3
    msg.predicted_landing_point.x, msg.predicted_landing_point.y = 2.05, -0.28
    return msg


def markers_of(arrays, ns):
    """Every Marker of namespace `ns` added in `arrays` (oldest first)."""
    return [m for a in arrays for m in a.markers if m.ns == ns and m.action == Marker.ADD]


def test_viz_node_draws_ball_prediction_goal_and_verdict(tmp_path):
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('viz', 'pp_viz.viz_node', parameters={'rate': 30.0}))
        arrays = g.received.setdefault('viz/markers', [])
        g.subscribe(MarkerArray, 'viz/markers', qos=MARKERS_QOS)
        pubs = {t: g.publisher(cls, t) for t, cls in (
            ('ball/state', BallState), ('ball/prediction', PredictedTrajectory),
            ('strike_goal', StrikeGoal), ('referee/result', RefereeResult))}
        # the latched table reaches a subscriber that joined after it was published
        g.wait_for_messages('viz/markers', 1)
        first = {(m.ns, m.id) for m in arrays[0].markers}
        assert {('table', 0), ('table', 1), ('net', 0)} <= first
        assert all(m.header.frame_id == 'table' for m in arrays[0].markers)
        for topic, pub in pubs.items():
            g.wait_for(lambda p=pub: p.get_subscription_count() > 0, f'viz subscribed {topic}')

        # the ball: states are read best effort, so send until the first one is drawn
        def drawn(ns):
            return lambda: markers_of(arrays, ns)

        k = 0
        while not markers_of(arrays, 'ball'):
            pubs['ball/state'].publish(state(1, 1.0 + 0.01 * k, (1.2 - 0.05 * k, 0.1, 0.3)))
            k += 1
            g.spin_once(0.02)
            assert k < 500, 'no ball marker came back'
        pubs['ball/state'].publish(state(1, 2.0, (1.0, 0.1, 0.3)))
        g.wait_for(lambda: markers_of(arrays, 'ball')[-1].pose.position.x == 1.0,
                   'the ball at its latest position', timeout=5.0)
        ball = markers_of(arrays, 'ball')[-1]
        assert ball.type == Marker.SPHERE and ball.scale.x == 0.04
        assert ball.header.stamp == to_time(2.0) and ball.header.frame_id == 'table'
        assert ball.lifetime.sec + 1e-9 * ball.lifetime.nanosec > 0.0
        trail = markers_of(arrays, 'fused_path')[-1]
        assert trail.type == Marker.LINE_STRIP and trail.points[-1].x == 1.0

        # the prediction (resent: best effort) and the goal (reliable)
        g.wait_for(lambda: pubs['ball/prediction'].publish(prediction(1, 2.0)) or
                   markers_of(arrays, 'predicted_path'), 'the predicted path', timeout=10.0)
        path = markers_of(arrays, 'predicted_path')[-1]
        assert len(path.points) == 12 and path.points[0].x == 1.0
        strike = markers_of(arrays, 'strike_point')[-1]
        assert (strike.pose.position.x, strike.pose.position.y) == (0.4, 0.12)
        pubs['strike_goal'].publish(goal(1, 2.0))
        g.wait_for(drawn('racket'), 'the racket', timeout=10.0)
        racket = markers_of(arrays, 'racket')[-1]
        assert racket.type == Marker.CYLINDER and racket.scale.x == 0.15
        o = racket.pose.orientation
        axis = matrix_from_quaternion((o.x, o.y, o.z, o.w))[:, 2]
        assert np.allclose(axis, np.array(NORMAL) / np.linalg.norm(NORMAL), atol=1e-9)
        target = markers_of(arrays, 'target')[-1]
        assert (target.pose.position.x, target.pose.position.y) == (2.1, -0.3)
        assert markers_of(arrays, 'predicted_landing')[-1].pose.position.x == 2.05

        # the verdict, then a new ball: DELETEALL first, the verdict kept
        result = header(RefereeResult(trajectory_id=1, outcome=RefereeResult.OUTCOME_RETURNED,
                                      landing_valid=True, target_valid=True,
                                      landing_error=0.07), 2.5)
        result.landing_point.x, result.landing_point.y = 2.0, -0.25
        pubs['referee/result'].publish(result)
        g.wait_for(drawn('verdict'), 'the verdict', timeout=10.0)
        assert markers_of(arrays, 'verdict')[-1].text == 'ball 1: returned, 70 mm from the target'
        assert markers_of(arrays, 'landing')[-1].pose.position.x == 2.0
        n = len(arrays)
        g.wait_for(lambda: pubs['ball/state'].publish(state(2, 3.0, (2.8, 0.0, 0.3))) or
                   any(m.action == Marker.DELETEALL for a in arrays[n:] for m in a.markers),
                   'a DELETEALL for the new ball', timeout=10.0)
        fresh = next(a for a in arrays[n:] if a.markers[0].action == Marker.DELETEALL)
        keys = {m.ns for m in fresh.markers[1:]}
        assert {'table', 'net', 'ball', 'landing', 'verdict'} <= keys
        assert not keys & {'racket', 'predicted_path', 'strike_point', 'target'}

        # a burst of states is coalesced: fewer arrays than states
        n = len(arrays)
        for k in range(200):
            pubs['ball/state'].publish(state(2, 3.01 + 0.001 * k, (2.8 - 0.01 * k, 0.0, 0.3)))
        g.wait_for(lambda: markers_of(arrays[n:], 'ball') and abs(
            markers_of(arrays[n:], 'ball')[-1].pose.position.x - (2.8 - 1.99)) < 1e-9,
            'the last state of the burst', timeout=10.0)
        assert len(arrays) - n < 100
        assert g.stop() == {'viz': 0}


def test_viz_node_refuses_a_bad_rate_in_one_line():
    env = dict(os.environ)
    ensure_private_domain(env)
    res = subprocess.run([sys.executable, '-m', 'pp_viz.viz_node', '--ros-args',
                          '-p', 'rate:=0.0'], capture_output=True, text=True, timeout=30,
                         env=env)
    assert res.returncode == 2, res.stderr
    assert 'rate' in res.stderr and 'Traceback' not in res.stderr
