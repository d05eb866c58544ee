"""The predictor's spin reaches the planner over DDS: the EKF predictor process fed a
topspin ball's states publishes its spin at the strike in the PredictedTrajectory, and the
planner process plans with it (spin_source auto), or with the estimate from the predicted
velocities once spin_source is set to estimate; every published OK goal's racket, flown
again in the planner's model, returns the ball under the apex bound."""

import re
import time

import numpy as np
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile

from pp_bringup.graph_harness import GraphHarness, GraphTimeout, position_states
from pp_bringup.processes import NodeSpec
from pp_common.config import config_path
from pp_common.trajectory_io import read_trajectories
from pp_msgs.msg import BallState, PredictedTrajectory, StrikeGoal
from pp_physics.contacts import racket_rebound
from pp_physics.racket_pose import racket_normal_from_quaternion
from pp_racket.adapters import strike_request
from pp_racket.outgoing import fly as fly_free
from pp_racket.base import PlannerConfig
from pp_racket.registry import make_planner
from pp_sim.dataset import GeneratorConfig, generate
from pp_sim.flight_samples import load_meta

RACKET_YAML = str(config_path('racket.yaml'))
#: [s] how far ahead of the last state's stamp the strike is when the ball is fed
AHEAD = 0.25
#: [s] between two reports of the planner's counts (pp_racket.planner_node.REPORT_PERIOD)
REPORT = 5.0


def topspin_flight(tmp_path):
    """A generated topspin flight (|w| > 100 rad/s) with enough states before AHEAD."""
    path = tmp_path / 'flights.csv'
    generate(GeneratorConfig(n=8, seed=2101), path)
    meta = load_meta(path)['trajectories']
    i = next(i for i, m in enumerate(meta)
             if m['preset'] == 'topspin' and m['strike'] is not None
             and m['strike']['t'] > AHEAD + 0.1 and np.linalg.norm(m['w0']) > 100.0)
    return read_trajectories(path)[i], meta[i]['strike']['t']


def states(traj, t_strike, tid, now):
    """The states of `traj` up to AHEAD s before its strike, the last one stamped `now`."""
    keep = traj.t <= t_strike - AHEAD
    t = traj.t[keep]
    return position_states(tid, now - t[-1] + t, traj.p[keep])


def normal_of(goal):
    o = goal.racket_pose.orientation
    return racket_normal_from_quaternion([o.x, o.y, o.z, o.w])


def return_apex(goal, req, config):
    """The apex [m, ball centre above the table] of the return the goal's racket makes of
    the request's ball, flown in the planner's nominal model until it comes down to the
    table surface (independent of the planner's own flight time)."""
    v = goal.racket_velocity
    v1, w1 = racket_rebound(req.ball_velocity, req.ball_spin, normal_of(goal),
                            np.array([v.x, v.y, v.z]), config.racket, config.ball)
    states = fly_free(req.hit_point, v1, w1, 1.5, config.ball)
    top = states[0][2]
    for s in states[1:]:
        if s[2] < config.ball.radius and s[5] < 0.0:
            break
        top = max(top, s[2])
    return top


def test_the_planner_plans_with_the_predictors_spin_over_dds(tmp_path):
    traj, t_strike = topspin_flight(tmp_path)
    config = PlannerConfig(speed_mode='free')     # racket.yaml's robot: free racket speed
    physics = make_planner('physics', config)
    with GraphHarness(tmp_path) as g:
        # the strike plane's hit: the states end AHEAD before the crossing, and the
        # spin matters there (the hit policies are the predictor graph test's)
        g.start(NodeSpec('predictor', 'pp_predict.predictor_node',
                         parameters={'predictor': 'physics/ekf', 'hit_policy': 'plane'}))
        planner = g.start(NodeSpec('planner', 'pp_racket.planner_node',
                                   params_files=[RACKET_YAML],
                                   parameters={'use_sim_time': False,
                                               'hit_policy': 'plane'}))
        goals = g.received.setdefault('strike_goal', [])
        g.subscribe(StrikeGoal, 'strike_goal', qos=QoSProfile(depth=500))
        g.subscribe(PredictedTrajectory, 'ball/prediction', qos=QoSProfile(depth=500))
        preds = g.received['ball/prediction']
        pub = g.publisher(BallState, 'ball/state', qos=QoSProfile(depth=500))
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'predictor subscribed')
        g.wait_for_publishers('strike_goal')
        client = AsyncParameterClient(g.node, 'planner')
        g.wait_for(client.services_are_ready, 'parameter services')

        def now():
            return g.node.get_clock().now().nanoseconds * 1e-9

        def publish(k):
            for m in states(traj, t_strike, 1000 + k, now()):
                pub.publish(m)
        g.warm_up(publish, lambda: any(m.trajectory_id >= 1000 and
                                       m.status == StrikeGoal.STATUS_OK for m in goals),
                  'warm-up goal')
        log = planner.log_path

        def fed(tids):
            """The first of balls `tids` that got an OK goal: on a loaded machine the
            burst of a ball's states can be predicted too late for every goal (each
            too-late goal is refused, not OK), so the next ball id is fed."""
            for tid in tids:
                for m in states(traj, t_strike, tid, now()):
                    pub.publish(m)
                try:
                    g.wait_for(lambda: any(m.trajectory_id == tid
                                           and m.status == StrikeGoal.STATUS_OK
                                           for m in goals), f'an OK goal for ball {tid}',
                               timeout=5.0)
                    return tid
                except GraphTimeout:
                    continue
            raise AssertionError(f'no OK goal for any of balls {list(tids)}')

        def fly(tids, source):
            """Feed balls `tids` until one gets an OK goal; every OK goal's normal of that
            ball against the physics planner's from the prediction it was planned from,
            the spin from `source`. (ball id, goals checked)."""
            tid = fed(tids)
            end = time.monotonic() + 0.3
            g.wait_for(lambda: time.monotonic() > end, 'the last goals of the ball')
            by_stamp = {(p.header.stamp.sec, p.header.stamp.nanosec): p
                        for p in preds if p.trajectory_id == tid}
            checked = differs = 0
            for goal in (m for m in goals if m.trajectory_id == tid
                         and m.status == StrikeGoal.STATUS_OK):
                pred = by_stamp[(goal.header.stamp.sec, goal.header.stamp.nanosec)]
                assert pred.predictor == 'physics/ekf' and pred.strike_spin_valid
                w = np.array([pred.strike_spin.x, pred.strike_spin.y, pred.strike_spin.z])
                assert w[1] < -100.0 and np.linalg.norm(w) < 600.0       # topspin
                target = np.array([goal.target_point.x, goal.target_point.y, 0.0])
                contrary = 'estimate' if source == 'prediction' else 'prediction'
                want, other = (physics.plan(strike_request(pred, target, config.ball, s)[0])
                               for s in (source, contrary))
                assert np.allclose(normal_of(goal), want.normal, atol=1e-9)
                # the return limit holds for the racket as published (a drive, not a lob)
                req = strike_request(pred, target, config.ball, source)[0]
                assert return_apex(goal, req, config) <= config.max_apex_height + 1e-3
                # late in the flight the estimate can come close to the prediction's spin:
                # the two plans must differ for some goal, not for every one
                differs += not np.allclose(normal_of(goal), other.normal, atol=1e-4)
                checked += 1
            assert checked >= 1 and differs >= 1, (checked, differs)
            return tid, checked

        # (a) spin_source auto: the prediction's spin, counted and logged
        assert fly(range(1, 4), 'prediction')[1]
        # the first plan (a warm-up ball's) logged its source; it has not changed since
        said = re.findall(r'plans take the incoming spin from: (\w+) \(spin_source (\w+), '
                          r'ball (\d+)\)', log.read_text())
        assert [s[:2] for s in said] == [('prediction', 'auto')] and int(said[0][2]) >= 1000
        # (b) spin_source set to estimate over DDS: the estimate, logged as the source
        fut = client.set_parameters([Parameter('spin_source', value='estimate')])
        g.wait_for(fut.done, 'set spin_source')
        assert fut.result().results[0].successful
        fut = client.set_parameters([Parameter('spin_source', value='guess')])
        g.wait_for(fut.done, 'set spin_source')
        assert 'not one of' in fut.result().results[0].reason
        tid, checked = fly(range(4, 7), 'estimate')
        assert checked
        # logged with the first ball planned after the change (one refused as too late
        # is planned too)
        said = re.compile(r'plans take the incoming spin from: estimate \(spin_source '
                          r'estimate, ball (\d+)\)')
        g.wait_for(lambda: said.search(log.read_text()), 'the change of source logged')
        assert 4 <= int(said.search(log.read_text()).group(1)) <= tid
        # the report counts each plan's source: every plan of the first balls and the
        # warm-ups from the prediction's spin, those after the change from the estimate
        reports = []

        def counted():
            reports[:] = re.findall(r"'spin_estimate': (\d+)", log.read_text())
            return bool(reports)
        g.wait_for(counted, 'a report with the spin counts', timeout=REPORT + 5.0)
        text = log.read_text()
        n_pred = int(re.findall(r"'spin_prediction': (\d+)", text)[-1])
        assert n_pred >= 2 and int(reports[-1]) >= 1 and "'spin_none'" not in text
        assert g.stop() == {'predictor': 0, 'planner': 0}
