"""The return limits on published goals: every STATUS_OK goal that the planner core sends
with the physics planner (the node's default, free racket speed) flies, in the nominal
model, a return under the apex limit that clears the net by the margin."""

import numpy as np

from pp_common.stamps import to_time
from pp_msgs.msg import PredictedTrajectory, StrikeGoal
from pp_physics.contacts import racket_rebound
from pp_physics.params import BallParams, TableParams
from pp_physics.racket_pose import racket_normal_from_quaternion
from pp_physics.simulate import simulate
from pp_racket.base import PlannerConfig, SPEED_FREE
from pp_racket.goals import GoalBook, GoalConfig
from pp_racket.pipeline import PlannerCore
from pp_racket.registry import make_planner
from pp_racket.targets import TargetSelector
from pp_racket.workspace import Workspace

BALL, TABLE, WS = BallParams(), TableParams(), Workspace()


def _prediction(tid, stamp, hit, velocity, spin):
    msg = PredictedTrajectory(trajectory_id=tid, predictor='test')
    msg.header.frame_id = 'table'
    msg.header.stamp = to_time(stamp)
    msg.strike_valid = True
    msg.strike_time = to_time(stamp + 0.5)
    msg.strike_point.x, msg.strike_point.y, msg.strike_point.z = hit
    msg.strike_velocity.x, msg.strike_velocity.y, msg.strike_velocity.z = velocity
    msg.strike_spin_valid = True
    msg.strike_spin.x, msg.strike_spin.y, msg.strike_spin.z = spin
    return msg


def _flown(goal, spin):
    """Apex and net-plane height [m] of the goal's racket applied in the nominal model."""
    o = goal.racket_pose.orientation
    n = racket_normal_from_quaternion([o.x, o.y, o.z, o.w])
    v = goal.racket_velocity
    b = goal.ball_velocity
    v1, w1 = racket_rebound(np.array([b.x, b.y, b.z]), np.asarray(spin, dtype=float), n,
                            np.array([v.x, v.y, v.z]))
    h = goal.hit_point
    ret = simulate((h.x, h.y, h.z), v1, w1, BALL, TABLE, t_max=3.0)
    first = ret.events[0]
    assert first.kind == 'bounce' and first.side == 'opponent', first
    before = ret.t <= first.t
    at_net = ret.p[np.argmin(np.abs(ret.p[:, 0] - TABLE.net_x))]
    return float(ret.p[before, 2].max()), float(at_net[2])


def test_no_published_goal_plans_a_return_over_the_apex_limit():
    config = PlannerConfig(speed_mode=SPEED_FREE)
    book = GoalBook(GoalConfig(lead_time=WS.lead_time, replan_period=0.0, lost_timeout=0.25))
    clock = [100.0]
    core = PlannerCore(make_planner('physics', config), 'physics', config, WS, book,
                       TargetSelector('grid9'), lambda: clock[0])
    rng = np.random.default_rng(2214)
    ok = 0
    for tid in range(1, 91):
        hit = (0.4, rng.uniform(-0.5, 0.5), rng.uniform(0.05, 0.4))
        velocity = (rng.uniform(-6.0, -3.0), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 2.5))
        spin = tuple(rng.uniform(-150.0, 150.0, 3) * np.array([0.3, 1.0, 0.6]))
        for goal in core.on_prediction(_prediction(tid, clock[0], hit, velocity, spin)):
            if goal.status != StrikeGoal.STATUS_OK:
                continue
            ok += 1
            apex, net_z = _flown(goal, spin)
            assert apex <= config.max_apex_height + 1e-3, (tid, apex)
            assert net_z >= TABLE.net_height + BALL.radius + config.min_net_clearance - 1e-3
        clock[0] += 1.0
    assert ok >= 80
