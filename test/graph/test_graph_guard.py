"""Who may command the robot, over Fast DDS: the guard node (pp_racket.guard_node) in its own
process, a signing publisher process with the planner's key, and a rogue process on the
same topic that sniffs every signed goal and answers it with a replay, tampered copies, a
forgery, copies signed with its own key (under the planner's key id and its own) and an
unsigned copy, and at the end replays a goal once it is stale. Only the planner's fresh
goals come out of the guard (goal, pose and twist), and its log names every refusal with
its count. Without a key the guard forwards every goal and says once that goals are
unauthenticated."""

import ast
import os
import re

from geometry_msgs.msg import PoseStamped, TwistStamped

from pp_bringup.graph_harness import GraphHarness
from pp_bringup.processes import NodeSpec, ProcessGroup
from pp_common.stamps import to_time
from pp_msgs.msg import StrikeGoal
from pp_racket.goal_auth import GoalVerifier, key_id_of, load_key, write_key_file

#: good goals the signer sends (the last a cancel, the others STATUS_OK)
N_GOALS = 4
#: [s] the guard's bound on a goal's age (room for the rogue's answers and a guard slow to
#: take them on a loaded machine; the signer's stale and future goals are 10 s off)
MAX_AGE = 6.0

#: the signer and the rogue: one small program, its role the first argument
PUBLISHER = r'''
"""Signer or rogue publisher of strike goals (test_graph_guard)."""
import sys
import time

import rclpy
from rclpy.serialization import deserialize_message, serialize_message

from pp_common.ros_qos import reliable
from pp_common.stamps import to_time
from pp_msgs.msg import StrikeGoal
from pp_racket.goal_auth import GoalSigner, load_key


def goal(k, t):
    g = StrikeGoal(trajectory_id=1 + k, goal_id=10 + k, planner='physics',
                   status=StrikeGoal.STATUS_OK, strike_valid=True)
    g.header.stamp, g.header.frame_id = to_time(t), 'table'
    g.hit_time = to_time(t + 0.3)
    g.racket_pose.position.x, g.racket_velocity.x = 0.3 + 0.01 * k, 1.5
    return g


def main():
    role, key_file, n, max_age, planner_id = sys.argv[1:6]
    n, max_age = int(n), float(max_age)
    key = load_key(key_file)
    rclpy.init()
    node = rclpy.create_node(role)
    # the rogue's 33 goals go out in bursts: a history deep enough to keep them all
    pub = node.create_publisher(StrikeGoal, 'strike_goal', reliable(100))

    def now():
        return node.get_clock().now().nanoseconds * 1e-9

    def spin_until(cond, what, timeout=60.0):
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                sys.exit(f'{role}: timed out waiting for {what}')
            rclpy.spin_once(node, timeout_sec=0.02)

    def send(msg):
        raw = msg if isinstance(msg, bytes) else serialize_message(msg)
        sent.add(raw)
        counters.add(deserialize_message(raw, StrikeGoal).auth_counter)
        pub.publish(raw)

    # what this process sent: the rogue answers only the planner's goals, never its own
    sent, counters, originals = set(), set(), []
    if role == 'signer':
        signer = GoalSigner(key)
        spin_until(lambda: pub.get_subscription_count() >= 2, 'the guard and the rogue')
        for k in range(n):
            g = goal(k, now())
            if k == n - 1:
                g.status = StrikeGoal.STATUS_CANCELLED
            send(signer.sign(g))
            end = time.monotonic() + 0.1
            spin_until(lambda: time.monotonic() > end, 'the pace')
        send(signer.sign(goal(90, now() - 10.0)))           # signed, but stale
        send(signer.sign(goal(91, now() + 10.0)))           # signed, from the future
    else:
        spin_until(lambda: pub.get_subscription_count() >= 1, 'the guard')

        def on_goal(raw):
            g = deserialize_message(raw, StrikeGoal)
            if raw in sent or g.auth_counter in counters or g.key_id != planner_id:
                return                                      # its own, come back
            if abs(now() - (g.header.stamp.sec + g.header.stamp.nanosec * 1e-9)) > 5.0:
                return                                      # the signer's stale and future
            originals.append(raw)
            send(raw)                                                       # replayed
            for field in ('trajectory_id', 'goal_id'):                      # tampered
                t = deserialize_message(raw, StrikeGoal)
                setattr(t, field, getattr(t, field) + 100)
                send(t)
            t = deserialize_message(raw, StrikeGoal)
            t.racket_pose.position.x += 0.1
            send(t)
            f = deserialize_message(raw, StrikeGoal)                        # forged
            f.auth_counter += 1000
            f.signature = bytes(range(32))
            send(f)
            w = GoalSigner(key, key_id=g.key_id).sign(deserialize_message(raw, StrikeGoal))
            send(w)                                         # its own key, the planner's id
            send(GoalSigner(key).sign(deserialize_message(raw, StrikeGoal)))  # its own id
            u = deserialize_message(raw, StrikeGoal)                        # unsigned
            u.signature, u.key_id, u.auth_counter = b'', '', 0
            send(u)
        node.create_subscription(StrikeGoal, 'strike_goal', on_goal, reliable(100), raw=True)
        spin_until(lambda: len(originals) >= n, f'{n} signed goals', timeout=120.0)
        first = deserialize_message(originals[0], StrikeGoal).header.stamp
        t_first = first.sec + first.nanosec * 1e-9
        spin_until(lambda: now() > t_first + max_age + 0.5, 'the first goal to go stale')
        pub.publish(originals[0])                           # replayed, stale by now
    if not pub.wait_for_all_acked(rclpy.duration.Duration(seconds=20.0)):
        sys.exit(f'{role}: not every goal was acknowledged')
    print(f'{role}: done', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
'''


def publisher(tmp_path, role, key_file, planner_id):
    """The NodeSpec of the signer or the rogue (the program above, run as a module)."""
    path = tmp_path / 'goal_publisher.py'
    if not path.exists():
        path.write_text(PUBLISHER)
    env = {'PYTHONPATH': os.pathsep.join([str(tmp_path), os.environ.get('PYTHONPATH', '')])}
    return NodeSpec(role, 'goal_publisher', args=[role, str(key_file), str(N_GOALS),
                                                  str(MAX_AGE), planner_id], env=env)


def log_text(log_dir, name):
    path = log_dir / f'{name}.log'
    return path.read_text(errors='replace') if path.exists() else ''


def test_only_the_planners_fresh_goals_pass_the_guard(tmp_path):
    good, rogue_key = tmp_path / 'planner.key', tmp_path / 'rogue.key'
    write_key_file(good)
    write_key_file(rogue_key)
    logs = tmp_path / 'logs'
    with GraphHarness(logs) as g:
        for topic, cls in (('guarded/strike_goal', StrikeGoal),
                           ('guarded/racket/pose', PoseStamped),
                           ('guarded/racket/twist', TwistStamped)):
            g.subscribe(cls, topic)
        g.start(NodeSpec('guard', 'pp_racket.guard_node', parameters={
            'key_files': [str(good)], 'max_age': MAX_AGE, 'max_ahead': 0.5,
            'report_period': 0.2}))
        for topic in ('guarded/strike_goal', 'guarded/racket/pose', 'guarded/racket/twist'):
            g.wait_for_publishers(topic, 1, timeout=60.0)
        g.wait_for_subscribers('strike_goal', 1, timeout=60.0)
        # the signer and the rogue exit when done: a group of their own
        senders = ProcessGroup(logs)
        planner_id = key_id_of(load_key(good))
        try:
            rogue = senders.start(publisher(tmp_path, 'rogue', rogue_key, planner_id))
            g.wait_for_subscribers('strike_goal', 2, timeout=60.0)       # the rogue sniffs
            signer = senders.start(publisher(tmp_path, 'signer', good, planner_id))
            for proc in (signer, rogue):
                g.wait_for(lambda p=proc: p.popen.poll() is not None,
                           f'the {proc.spec.name} to finish', timeout=180.0)
                assert proc.popen.returncode == 0, proc.tail()
        finally:
            senders.stop()
        goals = g.wait_for_messages('guarded/strike_goal', N_GOALS, timeout=30.0)
        poses = g.wait_for_messages('guarded/racket/pose', N_GOALS - 1, timeout=30.0)
        twists = g.wait_for_messages('guarded/racket/twist', N_GOALS - 1, timeout=30.0)
        received = 9 * N_GOALS + 3       # each good goal, 8 answers; stale, future, stale
        g.wait_for(lambda: f'received {received} goals' in log_text(logs, 'guard'),
                   f'the guard to report {received} goals', timeout=30.0)
        codes = g.stop()
    assert codes == {'guard': 0}, codes
    # exactly the planner's fresh goals, in order, untouched: they verify
    assert [(m.trajectory_id, m.goal_id) for m in goals] == \
        [(1 + k, 10 + k) for k in range(N_GOALS)]
    assert [m.status for m in goals] == [StrikeGoal.STATUS_OK] * (N_GOALS - 1) + \
        [StrikeGoal.STATUS_CANCELLED]
    check = GoalVerifier(load_key(good), 1e9)
    assert all(check.verify(m, 1.0 + m.header.stamp.sec)[0] for m in goals)
    assert [p.pose.position.x for p in poses] == [0.3 + 0.01 * k for k in range(N_GOALS - 1)]
    assert [p.header.stamp for p in poses] == [m.hit_time for m in goals[:-1]]
    assert all(t.twist.linear.x == 1.5 for t in twists)
    # every refusal named in the log, and counted
    log = log_text(logs, 'guard')
    for reason in ('bad signature', 'unsigned', "unknown key_id '", 'replayed: counter',
                   'stale: ', 'from the future: '):
        assert f'refused: {reason}' in log, reason
    final = re.findall(r'stopped: received (\d+) goals, forwarded (\d+), refused (\d+) '
                       r'(\{.*\})', log)
    assert final, log[-2000:]
    n, forwarded, refused, kinds = final[-1]
    assert (int(n), int(forwarded), int(refused)) == (received, N_GOALS, received - N_GOALS)
    assert ast.literal_eval(kinds) == {
        'unsigned': N_GOALS, 'unknown key_id': N_GOALS, 'bad signature': 5 * N_GOALS,
        'stale': 2, 'from the future': 1, 'replayed': N_GOALS}


def test_a_guard_without_a_key_forwards_every_goal_and_says_so_once(tmp_path):
    logs = tmp_path / 'logs'
    with GraphHarness(logs) as g:
        g.subscribe(StrikeGoal, 'guarded/strike_goal')
        g.start(NodeSpec('guard', 'pp_racket.guard_node'))
        pub = g.publisher(StrikeGoal, 'strike_goal')
        g.wait_for_publishers('guarded/strike_goal', 1, timeout=60.0)
        g.wait_for(lambda: pub.get_subscription_count() > 0, 'the guard', timeout=60.0)
        for k in range(3):
            m = StrikeGoal(trajectory_id=k, status=StrikeGoal.STATUS_OK)
            m.header.stamp = to_time(1.0)                       # unsigned and stale
            pub.publish(m)
        goals = g.wait_for_messages('guarded/strike_goal', 3, timeout=30.0)
        codes = g.stop()
    assert codes == {'guard': 0}, codes
    assert [m.trajectory_id for m in goals] == [0, 1, 2]
    assert log_text(logs, 'guard').count('goals are unauthenticated') == 1
