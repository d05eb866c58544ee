"""The planner and guard nodes in this process (rclpy, no graph): the planner signs every
goal just before publishing with `auth.key_file` and refuses a bad key file at start; the
guard forwards only goals that verify, with their pose pair, and counts the refusals."""

import pytest
import rclpy

from pp_common.ros_node import BadConfiguration
from pp_msgs.msg import StrikeGoal
from pp_racket.goal_auth import GoalSigner, GoalVerifier, write_key_file

KEY = bytes(range(32))
OTHER = bytes(range(100, 132))
NOW = 1_700_000_000.5
MAX_AGE = 0.5


def stamp_at(g, t):
    g.header.stamp.sec, g.header.stamp.nanosec = int(t), int(round((t % 1.0) * 1e9))


def example_goal():
    """A STATUS_OK goal of ball 7 with a racket pose, unsigned."""
    g = StrikeGoal(trajectory_id=7, goal_id=42, planner='physics',
                   status=StrikeGoal.STATUS_OK, strike_valid=True)
    g.header.frame_id = 'table'
    g.hit_time.sec = 1_700_000_001
    g.racket_pose.position.x, g.racket_velocity.x = 0.38, 1.5
    return g


def signed(t=NOW, signer=None):
    g = example_goal()
    stamp_at(g, t)
    return (signer or GoalSigner(KEY)).sign(g)


def key_file(tmp_path, key=KEY, name='goal.key'):
    """A key file of `key` in `tmp_path` (mode 0600)."""
    path = tmp_path / name
    write_key_file(path, key)
    return path


class Sent:
    """A publisher that keeps what it is given."""

    def __init__(self):
        self.msgs = []

    def publish(self, msg):
        self.msgs.append(msg)


def started(made, node_class):
    """A node of `node_class` (rclpy initialised by `ros`), destroyed at the test's end,
    whose goal, pose and twist publishers keep what they are given."""
    node = node_class()
    made.append(node)
    node.goal_pub, node.pose_pub, node.twist_pub = Sent(), Sent(), Sent()
    return node


@pytest.fixture
def ros():
    made = []

    def init(**params):
        args = ['--ros-args'] + [a for k, v in params.items() for a in ('-p', f'{k}:={v}')]
        rclpy.init(args=args)
        return made
    yield init
    for node in made:
        node.destroy_node()
    rclpy.try_shutdown()


def test_the_planner_signs_every_goal_just_before_publishing(tmp_path, ros):
    from pp_racket.planner_node import PlannerNode
    path = key_file(tmp_path)
    made = ros(**{'auth.key_file': str(path), 'auth.key_id': 'lab'})
    node = started(made, PlannerNode)
    for tid in (1, 2):
        g = example_goal()
        g.trajectory_id, g.auth_counter, g.key_id = tid, 0, ''
        stamp_at(g, NOW)
        node._publish(g)
    goals = node.goal_pub.msgs
    assert [g.key_id for g in goals] == ['lab', 'lab'] and len(node.pose_pub.msgs) == 2
    assert goals[1].auth_counter == goals[0].auth_counter + 1
    v = GoalVerifier(KEY, MAX_AGE, key_id='lab')
    assert [v.verify(g, NOW) for g in goals] == [(True, 'ok')] * 2
    (desc,) = node.describe_parameters(['auth.key_file'])
    assert desc.read_only and 'key file' in desc.description


def test_the_planner_without_a_key_sends_unsigned_goals(ros):
    from pp_racket.planner_node import PlannerNode
    made = ros()
    node = started(made, PlannerNode)
    node._publish(example_goal())
    assert node.signer is None and len(node.goal_pub.msgs[0].signature) == 0


def test_the_planner_refuses_a_world_readable_key_at_start(tmp_path, ros):
    from pp_racket.planner_node import PlannerNode
    path = key_file(tmp_path)
    path.chmod(0o644)
    ros(**{'auth.key_file': str(path)})
    with pytest.raises(BadConfiguration, match='group or others'):
        PlannerNode()


def test_the_guard_node_forwards_goals_that_verify_with_their_pose_pair(tmp_path, ros):
    from pp_racket.guard_node import GuardNode
    a, b = key_file(tmp_path, KEY, 'a.key'), key_file(tmp_path, OTHER, 'b.key')
    made = ros(key_files=f"['{a}', '{b}']", max_age=1.0)
    node = started(made, GuardNode)
    now = node.get_clock().now().nanoseconds * 1e-9
    good = signed(t=now)
    cancel = signed(t=now, signer=GoalSigner(OTHER))
    cancel.status = StrikeGoal.STATUS_CANCELLED
    GoalSigner(OTHER).sign(cancel)
    for g in (good, good, cancel, signed(t=now - 5.0), example_goal()):
        node._on_goal(g)
    assert node.goal_pub.msgs == [good, cancel]
    assert len(node.pose_pub.msgs) == len(node.twist_pub.msgs) == 1
    pose = node.pose_pub.msgs[0]
    assert pose.header.stamp == good.hit_time and pose.pose == good.racket_pose
    assert node.core.forwarded == 2 and node.received == 5
    assert {k: n for k, n in node.core.faults.counts.items() if n} == {
        'replayed': 1, 'stale': 1, 'unsigned': 1}
    assert 'refused 3' in node._summary()


def test_the_guard_node_without_keys_forwards_everything(ros):
    from pp_racket.guard_node import GuardNode
    made = ros()
    node = started(made, GuardNode)
    node._on_goal(example_goal())
    assert not node.core.authenticated and len(node.goal_pub.msgs) == 1


def test_the_guard_node_refuses_mismatched_key_ids(tmp_path, ros):
    from pp_racket.guard_node import GuardNode
    a = key_file(tmp_path)
    ros(key_files=f"['{a}']", key_ids="['x', 'y']")
    with pytest.raises(BadConfiguration, match='2 ids for 1 key files'):
        GuardNode()
