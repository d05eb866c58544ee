"""No command replayed by accident: the player's topic selection (pp_bag.replay.play_selection)
leaves out the strike goals and the racket pose pair of a session bag unless asked, and
`pp bag play --dry-run` lists what a play would publish, starting no node."""

import subprocess

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from pp_bag import cli
from pp_bag.replay import (BagError, COMMAND_TOPICS, open_bag, play_events, play_selection,
                           PlayConfig)
from pp_bag.tools import format_play_plan, play_plan
from pp_bag.writer import BagWriter
from pp_msgs.msg import BallState, StrikeGoal

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
#: topic -> (type, message class, messages, every how many ms)
SESSION = {'/ball/state': ('pp_msgs/msg/BallState', BallState, 40, 5),
           '/clock': ('rosgraph_msgs/msg/Clock', Clock, 20, 10),
           '/strike_goal': ('pp_msgs/msg/StrikeGoal', StrikeGoal, 4, 50),
           '/racket/pose': ('geometry_msgs/msg/PoseStamped', PoseStamped, 3, 60),
           '/racket/twist': ('geometry_msgs/msg/TwistStamped', TwistStamped, 3, 60),
           '/robot1/strike_goal': ('pp_msgs/msg/StrikeGoal', StrikeGoal, 2, 80),
           '/lab/goals': ('pp_msgs/msg/StrikeGoal', StrikeGoal, 1, 100),
           '/guarded/racket/pose': ('geometry_msgs/msg/PoseStamped', PoseStamped, 2, 80)}
COMMANDS = sorted(set(SESSION) - {'/ball/state', '/clock'})


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """A session-like bag: states and /clock, and every kind of command topic."""
    path = tmp_path_factory.mktemp('play') / 'session'
    w = BagWriter(path)
    for topic, (msgtype, cls, n, every) in SESSION.items():
        w.add_topic(topic, msgtype)
    events = sorted((k * every, topic) for topic, (_, _, n, every) in SESSION.items()
                    for k in range(n))
    for ms, topic in events:
        w.write(topic, T0 + ms * MS, serialize_message(SESSION[topic][1]()))
    w.close()
    return path


def test_the_command_topics_are_left_out_by_default_with_why(bag):
    assert 'strike_goal' in COMMAND_TOPICS and 'racket/twist' in COMMAND_TOPICS
    with open_bag(bag) as b:
        played, left_out = play_selection(b, PlayConfig())
        assert played == ['/ball/state', '/clock']
        assert sorted(left_out) == COMMANDS
        assert left_out['/strike_goal'] == ('a command topic (strike_goal); '
                                            '--include-commands plays it')
        assert left_out['/robot1/strike_goal'].startswith('a command topic (strike_goal)')
        assert left_out['/lab/goals'].startswith('a command type (pp_msgs/msg/StrikeGoal)')
        topics = {ev.topic for ev in play_events(b, PlayConfig())}
        assert topics == {'/ball/state', '/clock'}


def test_include_commands_puts_them_back_and_exclude_always_wins(bag):
    with open_bag(bag) as b:
        played, left_out = play_selection(b, PlayConfig(include_commands=True))
        assert played == sorted(SESSION) and left_out == {}
        played, left_out = play_selection(b, PlayConfig(include_commands=True,
                                                        exclude=('racket/pose', 'clock',
                                                                 'not/in/the/bag')))
        assert '/racket/pose' not in played and '/racket/twist' in played
        assert left_out == dict.fromkeys(['/clock', '/racket/pose'],
                                         'excluded (--exclude / exclude_topics)')
        played, left_out = play_selection(b, PlayConfig(exclude=('/clock',)))
        assert played == ['/ball/state'] and len(left_out) == len(COMMANDS) + 1
        played, left_out = play_selection(b, PlayConfig(topics=('ball/state',)))
        assert played == ['/ball/state'] and left_out['/clock'] == 'not in --topics'
        played, _ = play_selection(b, PlayConfig(topics=('strike_goal', 'ball/state'),
                                                 include_commands=True))
        assert played == ['/strike_goal', '/ball/state']


def test_naming_a_command_or_an_excluded_topic_to_play_is_refused(bag):
    with open_bag(bag) as b:
        with pytest.raises(BagError, match='is a command topic .* add --include-commands'):
            play_selection(b, PlayConfig(topics=('strike_goal',)))
        with pytest.raises(BagError, match='both in the topics to play and in the ones to '
                                           'exclude'):
            play_selection(b, PlayConfig(topics=('ball/state',), exclude=('ball/state',)))


def test_the_play_plan_counts_what_would_be_published(bag):
    res = play_plan(bag, PlayConfig(clock_rate=100.0))
    assert res['played'] == {'/ball/state': {'type': 'pp_msgs/msg/BallState', 'count': 40},
                             '/clock': {'type': 'rosgraph_msgs/msg/Clock', 'count': 20}}
    assert res['left_out']['/strike_goal']['count'] == 4 and not res['clock']
    text = format_play_plan(res)
    assert text.startswith(f'dry run: bag {bag} (0.195 s) would publish 60 messages on 2 '
                           'topics at rate 1; nothing published')
    assert '| /ball/state | pp_msgs/msg/BallState | 40 |' in text
    assert ('| /racket/twist | geometry_msgs/msg/TwistStamped | 3 | a command topic '
            '(racket/twist); --include-commands plays it |') in text
    later = play_plan(bag, PlayConfig(start_offset=0.1, topics=('ball/state',)))
    assert later['played']['/ball/state']['count'] == 20          # 100-195 ms


def test_pp_bag_play_dry_run_prints_the_plan_and_starts_nothing(bag, capsys, monkeypatch):
    def no_process(*args, **kwargs):
        raise AssertionError('--dry-run started a process')
    monkeypatch.setattr(subprocess, 'Popen', no_process)
    assert cli.main(['play', str(bag), '--dry-run']) == 0
    out = capsys.readouterr()
    assert '| /clock | rosgraph_msgs/msg/Clock | 20 |' in out.out and 'left out:' in out.out
    assert out.err == ''
    assert cli.main(['play', str(bag), '--dry-run', '--include-commands',
                     '--exclude', 'lab/goals']) == 0
    out = capsys.readouterr()
    assert out.err.startswith('WARN: --include-commands: the command topics are played')
    assert '| /strike_goal | pp_msgs/msg/StrikeGoal | 4 |' in out.out
    assert '| /lab/goals | pp_msgs/msg/StrikeGoal | 1 | excluded' in out.out
    assert cli.main(['play', str(bag), '--dry-run', '--topics', 'racket/pose']) == 2
    err = capsys.readouterr().err
    assert err.startswith('pp bag play: topic /racket/pose is a command topic') and \
        err.count('\n') == 1
    assert cli.main(['play', str(bag), '--topics', 'racket/pose']) == 2    # no node either
    assert 'add --include-commands' in capsys.readouterr().err
