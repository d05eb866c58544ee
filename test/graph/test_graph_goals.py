"""The sim node keeps an OK goal through a rejected re-plan and drops it on a cancel (DDS)."""

import dataclasses

from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_common.stamps import from_time, to_time
from pp_msgs.msg import BallState, RefereeResult, StrikeGoal
from pp_physics.contacts import racket_normal_from_angles
from pp_physics.params import BallParams
from pp_physics.racket_pose import racket_centre, racket_quaternion
from pp_sim.launcher import LauncherConfig
from pp_sim.referee import judge_strike, search_return_stroke
from pp_sim.world import World, WorldConfig

SEED = 3
FIRST_SERVE = 4.0


def strike_goal(traj_id, goal_id, cmd, deadline):
    """The STATUS_OK StrikeGoal a planner node sends for the referee's StrikeCommand."""
    goal = StrikeGoal(trajectory_id=traj_id, goal_id=goal_id, planner='test_oracle',
                      status=StrikeGoal.STATUS_OK, strike_valid=True)
    goal.hit_time, goal.deadline = to_time(cmd.t), to_time(deadline)
    n = racket_normal_from_angles(*cmd.orientation)
    pos, o = goal.racket_pose.position, goal.racket_pose.orientation
    pos.x, pos.y, pos.z = map(float, racket_centre(cmd.hit_point, n, BallParams().radius))
    o.x, o.y, o.z, o.w = map(float, racket_quaternion(n))
    goal.racket_velocity.x, goal.racket_velocity.y, goal.racket_velocity.z = cmd.racket_velocity
    goal.hit_point.x, goal.hit_point.y, goal.hit_point.z = map(float, cmd.hit_point)
    goal.target_point.x = 2.1
    return goal


def rejected_goal(traj_id, goal_id, status, cmd, deadline, reason):
    """A re-plan a planner node could not make: strike_valid, no pose (the identity)."""
    goal = StrikeGoal(trajectory_id=traj_id, goal_id=goal_id, planner='test_oracle',
                      status=status, reason=reason, strike_valid=True)
    goal.hit_time, goal.deadline = to_time(cmd.t), to_time(deadline)
    goal.racket_pose.orientation.w = 1.0
    goal.hit_point.x, goal.hit_point.y, goal.hit_point.z = map(float, cmd.hit_point)
    goal.target_point.x = 2.1
    return goal


def test_a_rejected_replan_leaves_the_ok_goal_executed_and_a_cancel_withdraws(tmp_path):
    # the node's world (same seed and configuration) says where ball 0 will be
    world = World(WorldConfig(first_serve=FIRST_SERVE, launcher=LauncherConfig()), seed=SEED)
    world.advance(FIRST_SERVE + 0.01)
    b = world.ball
    cmd = search_return_stroke(b.flight, b.serve.ball, b.serve.table, b.serve.racket)
    assert cmd is not None, 'no returning stroke found'
    expected, _ = judge_strike(b.flight, cmd, b.serve.ball, b.serve.table, b.serve.racket)
    deadline = cmd.t - 0.02
    ok = strike_goal(0, 1, cmd, deadline)
    # two re-plans for the same ball that found nothing executable (published by a
    # planner for information): each must leave goal 1 held
    no_solution = rejected_goal(0, 2, StrikeGoal.STATUS_NO_SOLUTION, cmd, deadline,
                                'no return onto the target at 1.5 m/s')
    limits = rejected_goal(0, 3, StrikeGoal.STATUS_REJECTED_LIMITS, cmd, deadline,
                           'safety gate: racket speed above the limit')

    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('sim', 'pp_sim.sim_node', parameters={
            'seed': SEED, 'n_balls': 2, 'first_serve': FIRST_SERVE, 'rate': 1.0}))
        g.subscribe(BallState, 'ball/truth', qos=2000)
        g.subscribe(RefereeResult, 'referee/result')
        pub = g.publisher(StrikeGoal, 'strike_goal')
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'sim subscribed to strike_goal')
        truth = g.received['ball/truth']
        g.wait_for(lambda: truth and truth[-1].trajectory_id == 0, 'ball 0 in flight',
                   timeout=30)
        for goal in (ok, no_solution, limits):
            pub.publish(goal)
        # ball 1: an OK goal, a rejected re-plan, then a cancel (ball lost) before the
        # deadline: nothing is executed
        g.wait_for(lambda: truth and truth[-1].trajectory_id == 1, 'ball 1 in flight',
                   timeout=30)
        t1 = from_time(truth[-1].header.stamp)
        cmd1 = dataclasses.replace(cmd, t=t1 + 0.4)
        pub.publish(strike_goal(1, 4, cmd1, deadline=t1 + 0.3))
        pub.publish(rejected_goal(1, 5, StrikeGoal.STATUS_NO_SOLUTION, cmd1, t1 + 0.3,
                                  'no return over the net'))
        cancel = StrikeGoal(trajectory_id=1, goal_id=6, planner='test_oracle',
                            status=StrikeGoal.STATUS_CANCELLED, reason='ball lost')
        pub.publish(cancel)
        results = g.wait_for_messages('referee/result', 2, timeout=60)
        codes = g.stop()
    assert codes == {'sim': 0}
    r0, r1 = results[:2]
    # the OK goal was executed: the ball returned exactly as the oracle's stroke returns it
    assert r0.trajectory_id == 0 and r0.outcome == RefereeResult.OUTCOME_RETURNED, r0.detail
    assert r0.hit and r0.hit_distance < 1e-6
    assert abs(r0.landing_point.x - expected.landing_point[0]) < 1e-6
    assert abs(r0.landing_point.y - expected.landing_point[1]) < 1e-6
    assert abs(r0.landing_error - expected.landing_error) < 1e-6
    assert r1.trajectory_id == 1 and r1.outcome == RefereeResult.OUTCOME_NO_GOAL, r1.detail
    assert not r1.hit and r1.detail == 'cancelled (goal 6: ball lost)', r1.detail
