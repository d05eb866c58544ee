"""The planner node in its own process: goals over DDS, planner switching, and the loop
sim -> predictor -> planner -> sim returning balls that the referee scores."""

import subprocess
import time

import numpy as np
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile

from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_common.domains import ensure_private_domain
from pp_common.config import config_path
from pp_common.stamps import from_time, to_time
from pp_msgs.msg import PredictedTrajectory, RefereeResult, StrikeGoal
from pp_physics.racket_pose import racket_normal_from_quaternion
from pp_sim.flight_samples import strike_crossing
from pp_sim.launcher import Launcher, LauncherConfig

RACKET_YAML = str(config_path('racket.yaml'))
#: the planner's clock is the system clock here: the probe stamps its predictions with it
WALL_CLOCK = {'use_sim_time': False}
#: [s] from a prediction's stamp to the hit: well before any lead time runs out
AHEAD = 0.6


def true_strikes(n, seed=11):
    """`n` true strike-plane crossings (point, velocity) of launched balls."""
    launcher = Launcher(LauncherConfig(), seed=seed)
    out = []
    while len(out) < n:
        c = strike_crossing(launcher.serve().trajectory, 0.4)
        if c is not None:
            out.append((c['point'], c['velocity']))
    return out


def prediction(tid, strike, stamp, ahead=AHEAD, valid=True):
    """A PredictedTrajectory of ball `tid` that crosses the strike plane `ahead` s after
    its stamp (the strike fields only: the planner needs no samples)."""
    msg = PredictedTrajectory(trajectory_id=tid, predictor='probe', observations_used=12)
    msg.header.stamp = to_time(stamp)
    msg.header.frame_id = 'table'
    msg.strike_valid = valid
    msg.strike_plane_x = 0.4
    msg.strike_time = to_time(stamp + ahead)
    (px, py, pz), (vx, vy, vz) = strike
    msg.strike_point.x, msg.strike_point.y, msg.strike_point.z = px, py, pz
    msg.strike_velocity.x, msg.strike_velocity.y, msg.strike_velocity.z = vx, vy, vz
    return msg


def set_param(g, client, name, value):
    fut = client.set_parameters([Parameter(name, value=value)])
    g.wait_for(fut.done, f'set {name}')
    return fut.result().results[0]


class Probe:
    """The probe's side of the planner: predictions and targets out, goals and poses in."""

    def __init__(self, g):
        self.g = g
        self.goals = g.received.setdefault('strike_goal', [])
        g.subscribe(StrikeGoal, 'strike_goal', qos=QoSProfile(depth=200))
        g.subscribe(PoseStamped, 'racket/pose', qos=QoSProfile(depth=200))
        g.subscribe(TwistStamped, 'racket/twist', qos=QoSProfile(depth=200))
        self.pred = g.publisher(PredictedTrajectory, 'ball/prediction', QoSProfile(depth=100))
        self.target = g.publisher(PointStamped, 'racket/target')

    def now(self):
        return self.g.node.get_clock().now().nanoseconds * 1e-9

    def send(self, tid, strike, **kw):
        """Publish a prediction of ball `tid` stamped now; wait for the goal it causes."""
        n = len(self.goals)
        self.pred.publish(prediction(tid, strike, self.now(), **kw))
        self.g.wait_for(lambda: any(m.trajectory_id == tid for m in self.goals[n:]),
                        f'a goal for ball {tid}', timeout=5.0)
        return [m for m in self.goals[n:] if m.trajectory_id == tid][-1]

    def set_target(self, x, y):
        msg = PointStamped()
        msg.header.frame_id = 'table'
        msg.point.x, msg.point.y = float(x), float(y)
        self.target.publish(msg)


def test_planner_node_goals_pose_pair_targets_and_switching(tmp_path):
    strikes = true_strikes(3)
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('planner', 'pp_racket.planner_node', params_files=[RACKET_YAML],
                         parameters=dict(WALL_CLOCK, target_pattern='alternate_corners',
                                         speed_mode='fixed',
                                         **{'return.max_apex_height': 3.0})))
        probe = Probe(g)
        g.wait_for(lambda: probe.pred.get_subscription_count() > 0, 'planner subscribed')
        g.wait_for(lambda: probe.target.get_subscription_count() > 0, 'target subscribed')
        g.wait_for_publishers('strike_goal')
        g.wait_for_publishers('racket/pose')
        client = AsyncParameterClient(g.node, 'planner')
        g.wait_for(client.services_are_ready, 'parameter services')
        # discovery matches each direction on its own: send throwaway balls until a goal
        # comes back, then drain
        for warm in range(1000, 1040):
            try:
                probe.send(warm, strikes[0])
                break
            except AssertionError:
                continue
        else:
            raise AssertionError('no goal came back in the warm-up')
        drain = time.monotonic() + 0.3
        g.wait_for(lambda: time.monotonic() > drain, 'warm-up goals to drain')
        for box in g.received.values():
            box.clear()

        # (b) a goal, and the standard pair an outside process receives
        goal = probe.send(1, strikes[0])
        assert goal.status == StrikeGoal.STATUS_OK, goal.reason
        assert goal.planner == 'physics' and goal.header.frame_id == 'table'
        o = goal.racket_pose.orientation
        n = racket_normal_from_quaternion([o.x, o.y, o.z, o.w])
        c = goal.racket_pose.position
        hit = np.array([c.x, c.y, c.z]) + 0.02 * n
        assert np.allclose(hit, strikes[0][0], atol=1e-9)
        assert from_time(goal.hit_time) - from_time(goal.deadline) > 0.0
        g.wait_for_messages('racket/pose', 1)
        g.wait_for_messages('racket/twist', 1)
        pose, twist = g.received['racket/pose'][0], g.received['racket/twist'][0]
        assert from_time(pose.header.stamp) == from_time(goal.hit_time)
        assert pose.pose == goal.racket_pose and pose.header.frame_id == 'table'
        assert twist.twist.linear == goal.racket_velocity
        assert abs(np.linalg.norm([twist.twist.linear.x, twist.twist.linear.y,
                                   twist.twist.linear.z]) - 1.5) < 1e-9    # fixed speed
        # alternating corners: ball 2 goes to the other deep corner than ball 1
        goal2 = probe.send(2, strikes[1])
        for m in (goal, goal2):
            assert m.target_point.x > 2.4 and abs(m.target_point.y) > 0.4
        assert goal.target_point.y * goal2.target_point.y < 0.0
        assert goal2.goal_id > goal.goal_id

        # a re-plan of ball 1 whose hit point moved: a newer goal replaces the first
        moved = ([strikes[0][0][0], strikes[0][0][1] + 0.03, strikes[0][0][2]], strikes[0][1])
        again = probe.send(1, moved)
        assert again.status == StrikeGoal.STATUS_OK and again.goal_id > goal2.goal_id
        assert again.target_point == goal.target_point          # one target per ball

        # a target from the topic overrides the pattern; one off the opponent's half is
        # refused and changes nothing
        probe.set_target(1.0, 0.0)
        probe.set_target(1.8, -0.2)
        for tid in range(10, 30):
            got = probe.send(tid, strikes[2])
            if abs(got.target_point.x - 1.8) < 1e-9:
                break
        else:
            raise AssertionError('the target override never arrived')
        assert got.target_point.y == -0.2 and got.status == StrikeGoal.STATUS_OK

        # withdrawn prediction: a cancel; too late: one STATUS_TOO_LATE goal, no pose
        cancel = probe.send(1, moved, valid=False)
        assert cancel.status == StrikeGoal.STATUS_CANCELLED and 'withdrawn' in cancel.reason
        late = probe.send(40, strikes[1], ahead=0.01)
        assert late.status == StrikeGoal.STATUS_TOO_LATE and 'deadline' in late.reason
        # a hit point outside the workspace box goes out rejected, with the reason
        out = probe.send(41, ([0.4, 0.1, 1.5], strikes[1][1]))
        assert out.status == StrikeGoal.STATUS_REJECTED_WORKSPACE and 'z 1.50' in out.reason

        # a bad prediction is counted and skipped; the node goes on
        bad = prediction(42, strikes[1], probe.now())
        bad.strike_point.z = float('nan')
        probe.pred.publish(bad)
        assert probe.send(43, strikes[1]).status == StrikeGoal.STATUS_OK

        # (a) switching the planner over DDS: an unknown name is refused with the known ones
        refused = set_param(g, client, 'planner', 'no_such_planner')
        assert not refused.successful and 'physics' in refused.reason
        assert probe.send(44, strikes[1]).planner == 'physics'
        for name in ('cascade_paper', 'lwr', 'physics'):
            assert set_param(g, client, 'planner', name).successful, name
            assert probe.send(50 + len(probe.goals), strikes[1]).planner == name
        # the distilled cascade plans the racket speed: a fixed-speed node refuses it
        refused = set_param(g, client, 'planner', 'cascade')
        assert not refused.successful and 'free speed' in refused.reason
        assert probe.send(50 + len(probe.goals), strikes[1]).planner == 'physics'
        assert not set_param(g, client, 'default_target', [0.5, 0.0, 0.0]).successful

        drain = time.monotonic() + 0.3
        g.wait_for(lambda: time.monotonic() > drain, 'last poses to arrive')
        ok = [m for m in probe.goals if m.status == StrikeGoal.STATUS_OK]
        assert len(g.received['racket/pose']) == len(ok)      # poses only for OK goals
        ids = [m.goal_id for m in probe.goals]
        assert ids == sorted(ids) and len(set(ids)) == len(ids)
        assert g.stop() == {'planner': 0}


def test_a_bad_workspace_stops_the_node_with_one_line(tmp_path):
    ensure_private_domain()
    spec = NodeSpec('planner', 'pp_racket.planner_node', params_files=[RACKET_YAML],
                    parameters={'workspace.lead_time': -0.5})
    res = subprocess.run(spec.command(), capture_output=True, text=True, timeout=60)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = [ln for ln in (res.stdout + res.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1 and 'lead_time' in lines[0] and 'FATAL' in lines[0], lines


def test_sim_predictor_and_planner_return_balls(tmp_path):
    """Most balls come back: the misses left are the planner's and the predictor's (a
    prediction withdrawn as the ball bounces at the strike plane, heavy spin)."""
    n_balls = 5
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('sim', 'pp_sim.sim_node', parameters={
            'seed': 2, 'n_balls': n_balls, 'rate': 0.5, 'truth_rate': 200.0,
            'first_serve': 3.0, 'pause': 0.5}))
        # the predictor works on the true states (200 Hz) instead of fused ones
        g.start(NodeSpec('predictor', 'pp_predict.predictor_node',
                         parameters={'state_topic': 'ball/truth'}))
        # the physics planner in free-speed mode: at the fixed 1.5 m/s it finds no
        # solution for about a third of the heavy-spin balls
        g.start(NodeSpec('planner', 'pp_racket.planner_node', params_files=[RACKET_YAML],
                         parameters={'planner': 'physics', 'speed_mode': 'free'}))
        g.subscribe(RefereeResult, 'referee/result')
        g.subscribe(StrikeGoal, 'strike_goal', qos=QoSProfile(depth=1000))
        results = g.wait_for_messages('referee/result', n_balls, timeout=120)
        goals = list(g.received['strike_goal'])
        codes = g.stop()
    assert codes == {'sim': 0, 'predictor': 0, 'planner': 0}
    details = [(r.trajectory_id, r.outcome, r.detail) for r in results]
    returned = [r for r in results if r.outcome == RefereeResult.OUTCOME_RETURNED]
    assert len(returned) > n_balls // 2, details
    assert all(r.hit and r.landed_on_opponent_half and r.landing_error < 0.5
               for r in returned), details
    # every returned ball had an OK goal with increasing ids, planned before its deadline
    for r in returned:
        mine = [m for m in goals if m.trajectory_id == r.trajectory_id]
        assert any(m.status == StrikeGoal.STATUS_OK for m in mine)
        assert [m.goal_id for m in mine] == sorted(m.goal_id for m in mine)
        assert all(from_time(m.header.stamp) <= from_time(m.deadline) for m in mine
                   if m.status == StrikeGoal.STATUS_OK)
