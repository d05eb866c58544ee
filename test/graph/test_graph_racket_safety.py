"""The planner node publishes no stale goals: the predictor process killed mid-flight, its
goal is withdrawn, a backlog of old predictions plans nothing, and the node goes on
planning fresh ones."""

import copy
import os
import signal
import subprocess
import time

import pytest

from rclpy.qos import QoSProfile

from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness, GraphTimeout, position_states
from pp_common.domains import ensure_private_domain
from pp_common.config import config_path
from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallState, PredictedTrajectory, StrikeGoal
from pp_common.trajectory_io import read_trajectories
from pp_sim.dataset import GeneratorConfig, generate
from pp_sim.flight_samples import load_meta

RACKET_YAML = str(config_path('racket.yaml'))
#: [s] the planner's limits for this test (the shipped defaults)
MAX_AGE = 0.25
LOST_TIMEOUT = 0.25
#: [s] how far ahead of the last state's stamp the strike is when the ball is fed
AHEAD = 0.5
#: [s] DDS and scheduling slack on this shared 2-core machine
SLACK = 0.3


def flight(tmp_path):
    """A generated flight that bounces in front of the strike plane and crosses it."""
    path = tmp_path / 'flights.csv'
    generate(GeneratorConfig(n=8, seed=2101), path)
    meta = load_meta(path)['trajectories']
    i = next(i for i, m in enumerate(meta)
             if m['strike'] is not None and m['bounces'][0]['point'][0] > 0.6
             and m['strike']['t'] > AHEAD + 0.08)
    return read_trajectories(path)[i], meta[i]['strike']['t']


def states(traj, t_strike, tid, now):
    """The states of `traj` up to AHEAD s before its strike, stamped so that the first one
    is `now` [s] (the probe's clock, the planner's too)."""
    keep = traj.t <= t_strike - AHEAD
    t = traj.t[keep]
    return position_states(tid, now - t[0] + t, traj.p[keep])


def fly(g, goals, pub, traj, t_strike, tid):
    """Publish ball `tid`'s states at the pace of their stamps, as a fusion node would (a
    burst of a whole flight would leave the predictor's last predictions older than
    max_prediction_age on a loaded machine, and the planner rightly plans none); returns
    the states sent."""
    sent = list(states(traj, t_strike, tid, goals.now()))
    for m in sent:
        stamp = from_time(m.header.stamp)
        while goals.now() < stamp:
            g.executor.spin_once(timeout_sec=max(0.0, min(0.002, stamp - goals.now())))
        pub.publish(m)
    return sent


def why_no_goal(goals, planner, tid):
    """What the probe saw of ball `tid` and what the planner logged: the failure report."""
    seen = [(m.status, m.reason) for _, m in goals.of(tid)]
    return f'goals for ball {tid}: {seen}; planner log tail:\n{planner.tail()}'


class Goals:
    """Every goal the probe receives, with the time the planner published it (the
    middleware's source timestamp, system clock like the planner's): what the planner decided
    when, whatever the probe's own delay in taking it on a loaded machine."""

    def __init__(self, g):
        self.g, self.got = g, []
        g.node.create_subscription(StrikeGoal, 'strike_goal', self._on, QoSProfile(depth=500))

    def _on(self, msg, info):
        self.got.append((1e-9 * info['source_timestamp'], msg))

    def now(self):
        return self.g.node.get_clock().now().nanoseconds * 1e-9

    def of(self, tid, since=-1.0):
        return [(t, m) for t, m in self.got if m.trajectory_id == tid and t >= since]


def spin_until(g, planner, condition, what, timeout=10.0):
    """Spin the probe until `condition()`; the planner must stay up (the predictor is
    killed on purpose, so the harness's all-nodes check cannot be used)."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert planner.popen.poll() is None, f'planner exited: {planner.tail()}'
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        g.executor.spin_once(timeout_sec=0.02)


def spin_for(g, planner, seconds):
    end = time.monotonic() + seconds
    spin_until(g, planner, lambda: time.monotonic() > end, f'{seconds} s')


def test_killed_predictor_no_stale_goals(tmp_path):
    traj, t_strike = flight(tmp_path)
    with GraphHarness(tmp_path) as g:
        predictor = g.start(NodeSpec('predictor', 'pp_predict.predictor_node',
                                     parameters={'predictor': 'physics/ekf'}))
        planner = g.start(NodeSpec('planner', 'pp_racket.planner_node',
                                   params_files=[RACKET_YAML], parameters={
                                       # every prediction of a flight comes in one burst
                                       # here: a first goal held for a smaller sigma would
                                       # age past max_prediction_age before its last
                                       # moment, so it is sent at once (send_sigma 10 m)
                                       'send_sigma': 10.0,
                                       'use_sim_time': False, 'speed_mode': 'free',
                                       'lost_timeout': LOST_TIMEOUT,
                                       'workspace.max_prediction_age': MAX_AGE}))
        goals = Goals(g)
        g.subscribe(PredictedTrajectory, 'ball/prediction', qos=QoSProfile(depth=500))
        preds = g.received['ball/prediction']
        pub = g.publisher(BallState, 'ball/state', qos=QoSProfile(depth=500))
        replay = g.publisher(PredictedTrajectory, 'ball/prediction', qos=QoSProfile(depth=10))
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'predictor subscribed')
        g.wait_for(lambda: replay.get_subscription_count() > 0, 'planner subscribed')
        g.wait_for_publishers('strike_goal')

        g.warm_up(lambda k: fly(g, goals, pub, traj, t_strike, 1000 + k),
                  lambda: any(m.trajectory_id >= 1000 and m.status == StrikeGoal.STATUS_OK
                              for _, m in goals.got), 'warm-up goal',
                  drain=LOST_TIMEOUT + SLACK)

        # (a) a ball in flight gets an OK goal, stamped with its prediction's stamp
        sent = fly(g, goals, pub, traj, t_strike, 1)
        try:
            g.wait_for(lambda: any(m.status == StrikeGoal.STATUS_OK
                                   for _, m in goals.of(1)), 'an OK goal for ball 1',
                       timeout=5.0)
        except GraphTimeout as exc:
            raise AssertionError(f'{exc}; {why_no_goal(goals, planner, 1)}') from None
        # (b) the predictor is killed while the goal is out, well before its deadline
        os.killpg(predictor.popen.pid, signal.SIGKILL)
        t_kill = goals.now()
        assert predictor.popen.wait(10) == -signal.SIGKILL
        spin_for(g, planner, LOST_TIMEOUT + MAX_AGE + 2 * SLACK)
        mine = goals.of(1)
        ok = [(t, m) for t, m in mine if m.status == StrikeGoal.STATUS_OK]
        # a prediction carries its latest state's stamp; the states sent are the reference,
        # not the probe's copies of the predictions: the last prediction the killed
        # predictor wrote may reach the planner and never the probe (no resend from a
        # dead writer)
        stamps = {from_time(m.header.stamp) for m in sent}
        assert {from_time(p.header.stamp) for p in preds if p.trajectory_id == 1} <= stamps
        for t, m in ok:       # every OK goal fresh: from a prediction, inside the max age
            assert from_time(m.header.stamp) in stamps
            assert t - from_time(m.header.stamp) <= MAX_AGE + SLACK, (t, m.header.stamp)
            assert t <= t_kill + MAX_AGE + SLACK
        after = [m for t, m in mine if t > t_kill and m.status != StrikeGoal.STATUS_OK]
        assert [m.status for m in after] == [StrikeGoal.STATUS_CANCELLED], after
        assert 'ball lost' in after[0].reason
        # the cancel came before the OK goal's deadline: the driver never executes it
        last_ok = ok[-1][1]
        assert from_time(after[0].header.stamp) < from_time(last_ok.deadline)

        # (c) the dead predictor's backlog arrives late: no goal from it, a log line
        n = len(goals.got)
        stale = preds[-1]
        assert stale.trajectory_id == 1 and stale.strike_valid
        replay.publish(stale)
        log = planner.log_path
        spin_until(g, planner, lambda: 'prediction stale: ' in log.read_text(), 'a stale log')
        future = copy.deepcopy(stale)
        future.header.stamp.sec = 2 ** 31 - 1
        replay.publish(future)
        spin_until(g, planner, lambda: 'prediction from the future' in log.read_text(),
                   'a from-the-future log')
        # (d) a fresh prediction is planned at once: the node is alive, the stale ones
        # (processed first, in order) made no goal
        fresh = copy.deepcopy(stale)
        now = goals.now()
        fresh.strike_time = to_time(now + AHEAD)
        fresh.header.stamp = to_time(now)
        fresh.trajectory_id = 2
        replay.publish(fresh)
        spin_until(g, planner, lambda: goals.of(2), 'a goal for the fresh prediction')
        assert goals.of(2)[0][1].status == StrikeGoal.STATUS_OK, goals.of(2)[0][1].reason
        assert all(m.trajectory_id == 2 for _, m in goals.got[n:])
        stale_line = next(ln for ln in log.read_text().splitlines()
                          if 'prediction stale: ' in ln)
        assert 'old at' in stale_line and 'max_prediction_age 0.250 s' in stale_line
        codes = g.stop()
    assert codes == {'predictor': -signal.SIGKILL, 'planner': 0}


@pytest.mark.parametrize('parameters,words', [
    ({'workspace.x_range': [0.8, -0.2]}, ['x_range', 'low < high']),
    ({'workspace.horizon': 0.05}, ['horizon', 'lead_time']),
    ({'workspace.max_racket_speed': 25.0}, ['workspace.max_racket_speed']),
    ({'speed_mode': 'fixed', 'racket_speed': 6.0, 'workspace.max_racket_speed': 5.0},
     ['racket_speed 6.0 m/s exceeds workspace.max_racket_speed 5.0 m/s']),
])
def test_inconsistent_limits_stop_the_node_naming_the_parameter(parameters, words):
    ensure_private_domain()
    spec = NodeSpec('planner', 'pp_racket.planner_node', params_files=[RACKET_YAML],
                    parameters=parameters)
    res = subprocess.run(spec.command(), capture_output=True, text=True, timeout=60)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = [ln for ln in (res.stdout + res.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1 and 'FATAL' in lines[0], lines
    for word in words:
        assert word in lines[0], lines
