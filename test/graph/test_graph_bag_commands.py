"""No command replayed by accident, over Fast DDS: `pp bag play` (the player in its own
process) of a session-like bag (states, /clock, strike goals and the racket pose pair, as a
recorded demo holds them) publishes no command topic by default, puts them back with a
warning under `--include-commands`, and `--dry-run` lists what it would publish, exits 0 and
starts no node."""

import subprocess
import sys

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from pp_bag.writer import BagWriter, qos_from_profile
from pp_bringup.graph_harness import GraphHarness
from pp_common.ros_qos import reliable, RELIABLE_QOS, STREAM_QOS
from pp_common.stamps import to_time
from pp_msgs.msg import BallState, StrikeGoal

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
N_STATES = 40
#: topic -> (type, class, messages, every how many ms, QoS offered when recorded)
SESSION = {'/ball/state': ('pp_msgs/msg/BallState', BallState, N_STATES, 5, STREAM_QOS),
           '/clock': ('rosgraph_msgs/msg/Clock', Clock, 20, 10, RELIABLE_QOS),
           '/strike_goal': ('pp_msgs/msg/StrikeGoal', StrikeGoal, 4, 50, RELIABLE_QOS),
           '/racket/pose': ('geometry_msgs/msg/PoseStamped', PoseStamped, 3, 60, RELIABLE_QOS),
           '/racket/twist': ('geometry_msgs/msg/TwistStamped', TwistStamped, 3, 60,
                             RELIABLE_QOS)}
COMMANDS = {'strike_goal': StrikeGoal, 'racket/pose': PoseStamped,
            'racket/twist': TwistStamped}


def message(cls, k):
    m = cls()
    if cls is BallState:
        m.trajectory_id = k
    if cls is Clock:
        m.clock = to_time(10.0 + 0.01 * k)
    if cls is StrikeGoal:
        m.trajectory_id, m.status = k, StrikeGoal.STATUS_OK
    return m


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('commands') / 'session'
    w = BagWriter(path)
    for topic, (msgtype, _, _, _, qos) in SESSION.items():
        w.add_topic(topic, msgtype, [qos_from_profile(qos)])
    events = sorted((k * every, topic, k) for topic, (_, _, n, every, _) in SESSION.items()
                    for k in range(n))
    for ms, topic, k in events:
        w.write(topic, T0 + ms * MS, serialize_message(message(SESSION[topic][1], k)))
    w.close()
    return path


def play(g, bag, *options):
    """`pp bag play BAG OPTIONS` in its own process, to its end; its output."""
    code, out = g.run([sys.executable, '-m', 'pp_bag.cli', 'play', str(bag), '--wait-for',
                       'ball/state', *options], 'pp bag play')
    assert code == 0, out
    return out


def test_pp_bag_play_publishes_no_command_topic_by_default(bag, tmp_path):
    with GraphHarness(tmp_path / 'logs') as g:
        states = g.subscribe(BallState, 'ball/state', reliable(100)) and \
            g.received['ball/state']
        for topic, cls in COMMANDS.items():
            g.subscribe(cls, topic, reliable(100))
        out = play(g, bag)
        g.wait_for(lambda: len(states) >= N_STATES, f'{N_STATES} states', timeout=10.0)
        assert all(g.received[t] == [] for t in COMMANDS), {t: len(g.received[t])
                                                            for t in COMMANDS}
        assert g.node.count_publishers('strike_goal') == 0
        assert '/ball/state: published 40' in out and '/clock: published 20' in out
        assert 'left out: /racket/pose (a command topic (racket/pose); --include-commands ' \
               'plays it)' in out
        assert 'strike_goal: published' not in out
        # asked for: the commands are played, with a warning
        out = play(g, bag, '--include-commands', '--exclude', 'racket/twist')
        g.wait_for(lambda: len(g.received['strike_goal']) >= 4 and
                   len(g.received['racket/pose']) >= 3, 'the commands', timeout=10.0)
        assert [m.trajectory_id for m in g.received['strike_goal']] == [0, 1, 2, 3]
        assert g.received['racket/twist'] == []
        assert '[WARN]' in out and 'include_commands: the command topics are played' in out
        assert '/strike_goal: published 4' in out


def test_pp_bag_play_dry_run_lists_what_it_would_publish(bag, tmp_path):
    with GraphHarness(tmp_path / 'logs') as g:
        g.subscribe(BallState, 'ball/state', reliable(100))
        proc = subprocess.run([sys.executable, '-m', 'pp_bringup.cli', 'bag', 'play',
                               str(bag), '--dry-run'], capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 0, proc.stderr
        assert g.node.count_publishers('ball/state') == 0
    lines = proc.stdout.splitlines()
    assert lines[0].startswith(f'dry run: bag {bag} ') and 'would publish 60 messages on 2 ' \
        'topics' in lines[0]
    assert '| /ball/state | pp_msgs/msg/BallState | 40 |' in lines
    assert '| /clock | rosgraph_msgs/msg/Clock | 20 |' in lines
    assert ('| /strike_goal | pp_msgs/msg/StrikeGoal | 4 | a command topic (strike_goal); '
            '--include-commands plays it |') in lines
    assert proc.stderr == ''
