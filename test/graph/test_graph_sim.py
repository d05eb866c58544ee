"""The sim node in its own process: 1 kHz truth (per sample and in the cameras' batches),
world clock, referee, strike goals over DDS (an OK goal kept through a rejected re-plan and
dropped on a cancel)."""

import dataclasses
import re

import numpy as np
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from pp_bringup.processes import NodeSpec
from pp_bringup.graph_harness import GraphHarness
from pp_msgs.msg import BallState, BallTruthBatch, RefereeResult, StrikeGoal
from pp_common.stamps import from_time, to_time
from pp_sim.adapters import truth_batch_from_msg, truth_from_msg
from pp_physics.contacts import racket_normal_from_angles
from pp_physics.params import BallParams
from pp_physics.racket_pose import racket_centre, racket_quaternion
from pp_sim.launcher import LauncherConfig
from pp_sim.referee import judge_strike, search_return_stroke
from pp_sim.world import World, WorldConfig

SEED = 3
FIRST_SERVE = 4.0


def strike_goal(traj_id, goal_id, cmd, deadline):
    """The StrikeGoal a planner node sends for the referee's StrikeCommand `cmd`."""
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


def returning_goal(flight, serve):
    """A StrikeGoal that returns this flight (the referee's oracle search, the ball's racket)."""
    cmd = search_return_stroke(flight, serve.ball, serve.table, serve.racket)
    assert cmd is not None, 'no returning stroke found'
    verdict, _ = judge_strike(flight, cmd, serve.ball, serve.table, serve.racket)
    return cmd, verdict


def test_sim_node_truth_clock_referee_and_strike(tmp_path):
    # the same world the node will run (same seed and configuration) tells the test
    # where ball 0 will be, so it can send a goal that returns it
    world = World(WorldConfig(first_serve=FIRST_SERVE, launcher=LauncherConfig()), seed=SEED)
    world.advance(FIRST_SERVE + 0.01)
    cmd, expected = returning_goal(world.ball.flight, world.ball.serve)
    goal = strike_goal(0, 2, cmd, deadline=cmd.t - 0.02)
    # an older goal (a stroke 20 cm off the ball) that arrives after the newer one
    older = strike_goal(0, 1, dataclasses.replace(
        cmd, hit_point=tuple(np.add(cmd.hit_point, [0.0, 0.2, 0.0]))), deadline=cmd.t - 0.02)

    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('sim', 'pp_sim.sim_node', parameters={
            'seed': SEED, 'n_balls': 2, 'first_serve': FIRST_SERVE, 'rate': 1.0}))
        g.subscribe(BallState, 'ball/truth', qos=QoSProfile(depth=5000))  # keep every one
        g.subscribe(RefereeResult, 'referee/result')
        g.subscribe(Clock, '/clock', qos=10)
        pub = g.publisher(StrikeGoal, 'strike_goal')
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'sim subscribed to strike_goal')
        bad = StrikeGoal(trajectory_id=0, goal_id=5, status=StrikeGoal.STATUS_OK,
                         strike_valid=True)    # zero quaternion: refused, node goes on
        bad.racket_pose.orientation.w = 0.0
        pub.publish(bad)
        # like a planner, send the goal once the ball is in flight; then the stale one
        g.wait_for_messages('ball/truth', 1, timeout=30)
        pub.publish(goal)
        pub.publish(older)
        # ball 1 gets a goal that is already past its deadline when it arrives
        truth = g.received['ball/truth']
        g.wait_for(lambda: truth and truth[-1].trajectory_id == 1, 'ball 1 in flight', timeout=30)
        t1 = from_time(truth[-1].header.stamp)
        late = strike_goal(1, 3, dataclasses.replace(cmd, t=t1 + 0.3), deadline=t1 - 0.01)
        pub.publish(late)
        results = g.wait_for_messages('referee/result', 2, timeout=60)
        truth = list(truth)
        clocks = list(g.received['/clock'])
        codes = g.stop()
    assert codes == {'sim': 0}
    r0, r1 = results[:2]
    assert r0.trajectory_id == 0 and r0.outcome == RefereeResult.OUTCOME_RETURNED, r0.detail
    assert r0.hit and r0.landed_on_opponent_half and r0.hit_distance < 1e-6
    assert r0.goal_valid and r0.goal_id == 2          # the referee names the executed goal
    assert not r1.goal_valid
    assert abs(r0.landing_point.x - expected.landing_point[0]) < 1e-6
    assert abs(r0.landing_error - expected.landing_error) < 1e-6
    assert r1.trajectory_id == 1 and r1.outcome == RefereeResult.OUTCOME_MISSED and not r1.hit
    m = re.fullmatch(r'goal for ball 1 arrived (\d+\.\d{3}) s after its deadline', r1.detail)
    assert m and float(m.group(1)) >= 0.01, r1.detail
    t = np.array([from_time(m.header.stamp) for m in truth if m.trajectory_id == 0])
    assert len(t) > 300 and np.allclose(np.diff(t), 0.001, atol=1e-6)   # every 1 kHz sample
    assert t[0] >= FIRST_SERVE and all(m.header.frame_id == 'table' for m in truth)
    # after the hit the truth follows the returned ball toward the opponent
    assert max(m.position.x for m in truth if m.trajectory_id == 0
               and from_time(m.header.stamp) > cmd.t + 0.1) > 1.0
    ct = [from_time(c.clock) for c in clocks]
    assert ct == sorted(ct) and ct[-1] > FIRST_SERVE


def test_a_rejected_replan_leaves_the_ok_goal_executed_and_a_cancel_withdraws(tmp_path):
    # the node's world (same seed and configuration) says where ball 0 will be
    world = World(WorldConfig(first_serve=FIRST_SERVE, launcher=LauncherConfig()), seed=SEED)
    world.advance(FIRST_SERVE + 0.01)
    cmd, expected = returning_goal(world.ball.flight, world.ball.serve)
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


def test_the_world_waits_until_its_clock_reaches_every_node_on_sim_time(tmp_path):
    """clock_subscribers = 2 and one /clock subscription: world time stops at the hold
    (first_serve - 0.3 s) and runs on, from there, once a second subscription matches."""
    with GraphHarness(tmp_path) as g:
        g.start(NodeSpec('sim', 'pp_sim.sim_node', parameters={
            'seed': SEED, 'n_balls': 1, 'first_serve': 1.0, 'clock_subscribers': 2}))
        g.subscribe(Clock, '/clock', qos=10)
        clocks = g.received['/clock']
        g.wait_for(lambda: len(clocks) >= 600, '600 /clock messages', timeout=30)
        held = max(from_time(m.clock) for m in clocks)
        assert held <= 0.7 + 1e-9       # running, 600 ticks of 2 ms would reach 1.2 s
        second = []
        g.node.create_subscription(Clock, '/clock', second.append, 10)
        g.wait_for(lambda: second and from_time(second[-1].clock) > 1.0,
                   'world time past the first serve', timeout=30)
        assert g.stop() == {'sim': 0}


def test_the_truth_batches_carry_every_truth_sample_once_in_order(tmp_path):
    """ball/truth_batch holds exactly the samples of ball/truth (as the camera reads them),
    at most `truth_batch` a message, stamped with the last; at 4 x real time a 2 ms tick
    makes 8 samples, so full batches of 5 go out and the rest before the tick's /clock."""
    with GraphHarness(tmp_path) as g:
        g.subscribe(BallState, 'ball/truth', qos=QoSProfile(depth=5000))
        g.subscribe(BallTruthBatch, 'ball/truth_batch', qos=QoSProfile(depth=5000))
        g.subscribe(RefereeResult, 'referee/result')
        # the world holds before its first serve until /clock has a subscriber: the probe
        # subscribes to it only once the sim's other publishers are discovered, so that at
        # 4 x real time no sample or verdict goes out before the probe hears it (a loaded
        # CI machine discovered the sim after both balls had been judged)
        g.start(NodeSpec('sim', 'pp_sim.sim_node', parameters={
            'seed': SEED, 'n_balls': 2, 'first_serve': 1.0, 'rate': 4.0, 'pause': 0.2,
            'truth_batch': 5, 'clock_subscribers': 1}))
        for topic in ('ball/truth', 'ball/truth_batch', 'referee/result'):
            g.wait_for_publishers(topic, 1, timeout=60.0)
        g.subscribe(Clock, '/clock', qos=10)
        g.wait_for_messages('referee/result', 2, timeout=60)
        truth, batches = g.received['ball/truth'], g.received['ball/truth_batch']
        g.wait_for(lambda: batches and truth and
                   batches[-1].header.stamp == truth[-1].header.stamp,
                   'the last batch', timeout=30)
        truth, batches = list(truth), list(batches)
        codes = g.stop()
    assert codes == {'sim': 0}
    singles = [truth_from_msg(m) for m in truth]
    got = [truth_batch_from_msg(b) for b in batches]
    assert len(singles) > 500 and {s.traj_id for s in singles} == {0, 1}
    np.testing.assert_array_equal(np.concatenate([b.t for b in got]), [s.t for s in singles])
    np.testing.assert_array_equal(np.concatenate([b.traj_id for b in got]),
                                  [s.traj_id for s in singles])
    np.testing.assert_array_equal(np.concatenate([b.p for b in got]), [s.p for s in singles])
    np.testing.assert_array_equal(np.concatenate([b.v for b in got]), [s.v for s in singles])
    sizes = [len(b) for b in got]
    assert max(sizes) == 5 and min(sizes) >= 1
    assert sum(n == 5 for n in sizes) > len(sizes) / 3, sizes
    assert all(m.header.frame_id == 'table' for m in batches)
    assert all(from_time(m.header.stamp) == b.t[-1] for m, b in zip(batches, got))
