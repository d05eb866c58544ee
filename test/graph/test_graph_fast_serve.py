"""Fast serves (12-14 m/s) through the real predictor and planner processes: each gets its
STATUS_OK goal before the deadline, the first one held for a surer prediction until its
last moment (send_sigma 0: every prediction with a covariance is unsure)."""

import time
from dataclasses import replace

import numpy as np

from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness, position_states
from pp_common.config import config_path
from pp_common.ros_qos import RELIABLE_QOS, STREAM_QOS
from pp_common.stamps import from_time
from pp_msgs.msg import BallState, StrikeGoal
from pp_sim.flight_samples import sample_truth, strike_crossing
from pp_sim.launcher import Launcher, LauncherConfig

#: the cameras' frame rate (config/rigs/paper000.yaml): one fused state per frame
RATE = 169.0
LEAD_TIME = 0.1        # workspace.lead_time of config/racket.yaml
#: the held goal's last moment, this long before the deadline [s]: the window in which the
#: planner's 10 ms poll (or a prediction) must run. 40 ms lost a ball once in a fresh
#: clone's full run on 2 cores, the planner's process starved by the predictor's and this
#: test's; 80 ms leaves room for such a stall
SEND_MARGIN = 0.08


def fast_serves(n, seed=5):
    """`n` serves of 12-14 m/s whose strike point is well above the table."""
    cfg = replace(LauncherConfig(), speed_median=13.0, speed_log_sigma=0.05,
                  speed_range=(12.0, 14.0))
    launcher = Launcher(cfg, seed=seed)
    out = []
    while len(out) < n:
        s = launcher.serve()
        c = strike_crossing(s.trajectory, 0.4)
        if c is not None and c['point'][2] > 0.12:
            out.append((s, c))
    return out


def fly(g, tid, serve, crossing, rng):
    """Publish the serve's states in real time (stamped on the wall clock, 1 mm noise) up
    to its strike-plane crossing; returns the wall time of its true hit."""
    times = np.arange(0.0, crossing['t'] - 0.5 / RATE, 1.0 / RATE)
    p = sample_truth(serve.trajectory, times)[0] + rng.normal(0.0, 0.001, (len(times), 3))
    t0 = time.time() + 0.02
    for msg in position_states(tid, t0 + times, p):
        due = from_time(msg.header.stamp)
        while time.time() < due:
            g.spin_once(timeout=max(0.0, due - time.time()))
        g.pub.publish(msg)
    return t0 + crossing['t']


def test_fast_serves_get_their_ok_goal_before_the_deadline(tmp_path):
    serves = fast_serves(4)
    rng = np.random.default_rng(3)
    arrived = []          # (wall time, goal) of each goal, as the probe receives it
    with GraphHarness(tmp_path) as g:
        # the hit at the strike plane x = 0.4 m, the truth's crossing (the goal timing
        # does not depend on where the hit is chosen)
        g.start(NodeSpec('predictor', 'pp_predict.predictor_node',
                         params_files=[str(config_path('predict.yaml'))],
                         parameters={'hit_policy': 'plane'}))
        g.start(NodeSpec('planner', 'pp_racket.planner_node',
                         params_files=[str(config_path('racket.yaml'))],
                         parameters={'use_sim_time': False, 'speed_mode': 'free',
                                     'send_sigma': 0.0, 'send_margin': SEND_MARGIN,
                                     'hit_policy': 'plane'}))
        g.node.create_subscription(StrikeGoal, 'strike_goal',
                                   lambda m: arrived.append((time.time(), m)), RELIABLE_QOS)
        g.pub = g.publisher(BallState, 'ball/state', STREAM_QOS)
        g.wait_for_subscribers('ball/state')
        g.wait_for_publishers('strike_goal')
        # discovery matches each direction on its own: a throwaway flight until a goal
        # comes back
        g.warm_up(lambda k: fly(g, 1000 + k, *serves[0], rng), lambda: bool(arrived),
                  'goal of a warm-up flight', tries=10, timeout=1.0)
        arrived.clear()
        hits = {}
        for tid, (serve, crossing) in enumerate(serves[1:], start=1):
            hits[tid] = fly(g, tid, serve, crossing, rng)
            end = time.monotonic() + 0.3
            g.wait_for(lambda: time.monotonic() > end, f'the goals of ball {tid}')
        codes = g.stop()
    assert codes == {'predictor': 0, 'planner': 0}
    for tid, t_hit in hits.items():
        mine = [(t, m) for t, m in arrived if m.trajectory_id == tid]
        statuses = [m.status for _, m in mine]
        assert StrikeGoal.STATUS_OK in statuses, [m.reason for _, m in mine]
        assert StrikeGoal.STATUS_TOO_LATE not in statuses
        t_sent, first = next((t, m) for t, m in mine if m.status == StrikeGoal.STATUS_OK)
        deadline = from_time(first.deadline)
        assert abs(from_time(first.hit_time) - t_hit) < 0.01       # the predicted hit
        assert abs(deadline - (from_time(first.hit_time) - LEAD_TIME)) < 1e-6
        # before the deadline, and held (send_sigma 0) until its last moment: not sent at
        # the first prediction, some 190 ms before the hit
        assert t_sent < deadline, (t_hit - t_sent, first.reason)
        assert t_sent > deadline - SEND_MARGIN - 0.02, t_hit - t_sent
