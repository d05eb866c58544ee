"""Core of the bag player (`pp bag play`, `pp_bag.player_node`): no rclpy.

A rosbag2 bag (metadata.yaml + MCAP, as the recorder writes it) is opened with
:func:`open_bag`; :func:`play_events` turns its messages into a time line of events, each
with the wall-clock offset [s] from the start of playing at which it is due:

* a message is due at ``(t - t_start) / rate`` where ``t`` is its recorded (receive) time
  and ``t_start`` the bag's start plus ``start_offset``, so the original spacing is kept,
  scaled by ``rate``;
* with ``clock_rate`` > 0, a ``/clock`` tick every ``1 / clock_rate`` s of wall time carries
  the bag time at that instant (as ``ros2 bag play --clock``);
* with ``loop``, the bag starts again right after its last message, the offsets counting on.

**Commands are not replayed by accident.** A bag of a session holds the planner's strike
goals and racket pose pair; played beside a live robot driver, they would replay the
session's swings. :func:`play_selection` leaves out by default every command topic
(:data:`COMMAND_TOPICS`, under any namespace, and any topic of a type in
:data:`COMMAND_TYPES`, whatever its name) and every topic of ``exclude``;
``include_commands`` puts the command topics back (the player warns), never the excluded
ones. Naming a command topic in ``topics`` without ``include_commands``, or a topic both in
``topics`` and in ``exclude``, is refused.

The node only sleeps until each event's offset and publishes the raw bytes; time is passed
in, nothing here reads a clock. :func:`replay_qos` picks the QoS a topic is replayed with
from the QoS profiles its publishers offered when it was recorded.

A topic recorded with another definition of its type than the installed one (a pp_msgs
type of another contract version, docs/MESSAGES.md: its recorded type hash differs) cannot
be decoded or replayed into the graph: its bytes would be read as the wrong fields.
:meth:`Bag.check_types` refuses it with a BagError naming the topic; the player and the
bag tools call it before they touch the topic's messages.
"""

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

_LOG = logging.getLogger(__name__)

CLOCK_TOPIC = '/clock'
#: topics that command the robot (the planner's goals and pose pair, and the guard's,
#: pp_racket.guard_node): left out of a play unless ``include_commands``; a topic matches
#: by its name or its last segments (``/robot1/strike_goal`` is one)
COMMAND_TOPICS = ('strike_goal', 'racket/pose', 'racket/twist', 'guarded/strike_goal',
                  'guarded/racket/pose', 'guarded/racket/twist')
#: types that are a command whatever the topic's name
COMMAND_TYPES = ('pp_msgs/msg/StrikeGoal',)
#: depth of a replayed topic's publisher when the bag recorded no offered QoS
DEFAULT_DEPTH = 100


@dataclass(frozen=True)
class ReplayQos:
    """The QoS a topic is replayed with (plain data; the node makes an rclpy profile)."""

    reliable: bool = True
    transient_local: bool = False
    depth: int = DEFAULT_DEPTH


def _enum_name(value) -> str:
    return str(getattr(value, 'name', value)).upper()


def replay_qos(offered: Sequence[object]) -> ReplayQos:
    """The QoS to replay a topic with, from its recorded offered QoS profiles.

    One publisher, or publishers that agree: their reliability and durability. Publishers
    that disagree: reliable (a reliable publisher serves reliable and best-effort
    subscribers alike) and transient local only if every one was. Depth: DDS discovery
    does not carry a publisher's history, so what a recorder stores there (`ros2 bag
    record` too) is 0 / unknown: a volatile topic is replayed keeping the last
    ``DEFAULT_DEPTH`` (a burst is not cut short), a transient-local one keeping the last
    (latched) message, unless the bag states a larger depth. Nothing recorded: reliable,
    volatile. `offered` holds rosbags ``Qos`` tuples (or anything with ``reliability``,
    ``durability``, ``depth`` attributes).
    """
    if not offered:
        return ReplayQos()
    rel = {_enum_name(q.reliability) for q in offered}
    dur = {_enum_name(q.durability) for q in offered}
    latched = dur == {'TRANSIENT_LOCAL'}
    depth = max([int(q.depth) for q in offered] + [1 if latched else DEFAULT_DEPTH])
    return ReplayQos(reliable=rel != {'BEST_EFFORT'}, transient_local=latched, depth=depth)


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag."""

    name: str
    msgtype: str
    count: int
    qos: ReplayQos
    digest: str = ''        #: recorded type hash (``RIHS01_...``); '' when the bag has none


@dataclass
class PlayConfig:
    """What to play and how (the player node's parameters)."""

    rate: float = 1.0
    loop: bool = False
    topics: Tuple[str, ...] = ()
    start_offset: float = 0.0
    clock_rate: float = 0.0          #: /clock ticks per wall second; 0 = none
    exclude: Tuple[str, ...] = ()    #: topics always left out (present or not)
    include_commands: bool = False   #: play the command topics too (COMMAND_TOPICS)

    def __post_init__(self):
        if not (isinstance(self.rate, (int, float)) and math.isfinite(self.rate)
                and self.rate > 0.0):
            raise ValueError(f'rate: must be a finite number > 0, got {self.rate!r}')
        if not (math.isfinite(self.start_offset) and self.start_offset >= 0.0):
            raise ValueError(f'start_offset: must be >= 0 [s], got {self.start_offset!r}')
        if not (math.isfinite(self.clock_rate) and self.clock_rate >= 0.0):
            raise ValueError(f'clock_rate: must be >= 0 [Hz], got {self.clock_rate!r}')
        self.topics = tuple(self.topics)
        self.exclude = tuple(self.exclude)


@dataclass(frozen=True)
class Event:
    """One thing to do at ``offset`` [s] of wall time since playing began.

    ``topic`` is the topic to publish ``raw`` on; for a generated clock tick it is
    ``CLOCK_TOPIC`` with ``raw`` None and ``t_ns`` the bag time to publish.
    """

    offset: float
    topic: str
    t_ns: int
    raw: Optional[bytes]

    @property
    def is_clock_tick(self) -> bool:
        return self.raw is None


class BagError(ValueError):
    """A path that is no readable bag, or a topic it does not hold."""


@dataclass
class Bag:
    """An open bag: its topics and time span; messages read on demand."""

    path: Path
    topics: Dict[str, BagTopic]
    start_ns: int
    end_ns: int
    recovered: Optional[Dict[str, int]] = None
    _reader: object = field(default=None, repr=False)

    @property
    def duration(self) -> float:
        """Time from the first to the last message [s]."""
        return max(0, self.end_ns - self.start_ns) * 1e-9

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def select(self, topics: Sequence[str] = ()) -> List[str]:
        """The topics to play: `topics` (every one must be in the bag), or all when empty.

        Names may be given with or without the leading slash.
        """
        if not topics:
            return sorted(self.topics)
        out = []
        for name in topics:
            full = resolve_topic(name, self.topics)
            if full is None:
                raise BagError(f'topic {name!r} is not in bag {self.path} (topics: '
                               f'{", ".join(sorted(self.topics))})')
            if full not in out:
                out.append(full)
        return out

    def type_problem(self, topic: str) -> Optional[str]:
        """Why `topic` cannot be decoded with the installed message classes, or None.

        Checked are the types of the interface packages pp_bag.typestore registers from
        their installed .msg files (pp_msgs): the recorded type hash against the installed
        definition's. A topic recorded without a type hash is not checked.
        """
        from pp_bag.typestore import INSTALLED_PACKAGES, ensure_type, typestore

        t = self.topics[topic]
        if not t.digest or t.msgtype.split('/')[0] not in INSTALLED_PACKAGES:
            return None
        store = typestore()
        try:
            ensure_type(store, t.msgtype)
        except ValueError as exc:
            return f'topic {topic}: {exc}'
        installed = store.hash_rihs01(t.msgtype)
        if installed == t.digest:
            return None
        return (f'topic {topic} was recorded with another definition of {t.msgtype} than '
                f'the installed one (type hash {t.digest}, installed {installed}): a bag of '
                'another pp_msgs contract version, which these tools cannot decode '
                '(docs/MESSAGES.md)')

    def check_types(self, topics: Sequence[str]) -> None:
        """BagError naming the first of `topics` whose type is not the installed one
        (:meth:`type_problem`)."""
        for name in topics:
            problem = self.type_problem(name)
            if problem is not None:
                raise BagError(f'bag {self.path}: {problem}')

    def messages(self, topics: Sequence[str], start_ns: Optional[int] = None
                 ) -> Iterator[Tuple[str, int, bytes]]:
        """(topic, recorded time [ns], raw CDR bytes) of `topics`, in time order."""
        conns = [c for c in self._reader.connections if c.topic in set(topics)]
        if not conns:
            return
        for conn, t_ns, raw in self._reader.messages(connections=conns, start=start_ns):
            yield conn.topic, int(t_ns), bytes(raw)

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def resolve_topic(name: str, topics) -> Optional[str]:
    """`name` as it is spelt among `topics` (with or without the leading slash), or None."""
    for cand in (name, '/' + name.lstrip('/'), name.lstrip('/')):
        if cand in topics:
            return cand
    return None


def command_reason(topic: BagTopic) -> Optional[str]:
    """Why `topic` commands the robot (a name of COMMAND_TOPICS, a type of COMMAND_TYPES),
    or None."""
    name = topic.name.lstrip('/')
    for command in COMMAND_TOPICS:
        if name == command or name.endswith('/' + command):
            return f'a command topic ({command})'
    if topic.msgtype in COMMAND_TYPES:
        return f'a command type ({topic.msgtype})'
    return None


def play_selection(bag: Bag, config: PlayConfig) -> Tuple[List[str], Dict[str, str]]:
    """(the topics a play publishes, {each topic of the bag left out: why}): the topics
    of ``config.topics`` (all when empty) but the command topics (unless
    ``config.include_commands``) and the ``config.exclude`` ones. BagError for a topic the
    bag lacks, a command topic named in ``topics`` without ``include_commands``, or a topic
    both in ``topics`` and in ``exclude``."""
    wanted = bag.select(config.topics)
    excluded = {resolve_topic(n, bag.topics) for n in config.exclude} - {None}
    named = set(wanted) if config.topics else set()
    played, left_out = [], {}
    for name in sorted(bag.topics):
        command = command_reason(bag.topics[name])
        if name in excluded:
            if name in named:
                raise BagError(f'topic {name} is both in the topics to play and in the '
                               'ones to exclude')
            left_out[name] = 'excluded (--exclude / exclude_topics)'
        elif command is not None and not config.include_commands:
            if name in named:
                raise BagError(f'topic {name} is {command}: a live driver would execute '
                               'it; add --include-commands (include_commands:=true) to play '
                               'it')
            left_out[name] = f'{command}; --include-commands plays it'
        elif name not in wanted:
            left_out[name] = 'not in --topics'
        else:
            played.append(name)
    return [n for n in wanted if n in played], left_out


def _recover(path: Path) -> Optional[Dict[str, int]]:
    """Write the missing metadata.yaml of an MCAP bag (pp_bag.recover), if present."""
    try:
        from pp_bag.recover import recover
    except ImportError:
        return None
    return recover(path)


def open_bag(path) -> Bag:
    """Open the rosbag2 bag directory `path`; BagError naming the path if it is none.

    A directory with an MCAP file but no metadata.yaml (a recording that was killed) is
    re-indexed first (:func:`pp_bag.recover.recover`).
    """
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    path = Path(path)
    if not path.exists():
        raise BagError(f'bag {path} does not exist')
    if path.is_file():
        if path.suffix == '.mcap' or path.name == 'metadata.yaml':
            path = path.parent
        else:
            raise BagError(f'bag {path} is a file; a rosbag2 bag is a directory with '
                           'metadata.yaml')
    recovered = None
    if not (path / 'metadata.yaml').exists():
        if not list(path.glob('*.mcap')):
            raise BagError(f'{path} is not a bag: no metadata.yaml and no .mcap file')
        recovered = _recover(path)
        if recovered is None or not (path / 'metadata.yaml').exists():
            raise BagError(f'{path}: no metadata.yaml; re-index the bag with '
                           '`pp bag reindex`')
    reader = Reader(path)
    try:
        reader.open()
    except (ReaderError, OSError, ValueError, KeyError) as exc:
        raise BagError(f'bag {path} cannot be read: {exc}') from exc
    topics: Dict[str, BagTopic] = {}
    for conn in reader.connections:
        offered = list(getattr(conn.ext, 'offered_qos_profiles', []) or [])
        old = topics.get(conn.topic)
        count = conn.msgcount + (old.count if old else 0)
        topics[conn.topic] = BagTopic(conn.topic, conn.msgtype, count, replay_qos(offered),
                                      conn.digest or '')
    # rosbags' end_time is one past the last message
    start = reader.start_time if reader.message_count else 0
    end = reader.end_time - 1 if reader.message_count else 0
    return Bag(path, topics, int(start), int(end), recovered, reader)


def clock_ticks(t0_ns: int, t1_ns: int, rate: float, clock_rate: float,
                base: float = 0.0) -> Iterator[Event]:
    """/clock ticks every ``1 / clock_rate`` s of wall time over bag time [t0, t1]."""
    period = 1.0 / clock_rate
    k = 0
    while True:
        offset = k * period
        t_ns = t0_ns + int(round(offset * rate * 1e9))
        if t_ns > t1_ns:
            return
        yield Event(base + offset, CLOCK_TOPIC, t_ns, None)
        k += 1


def start_time(bag: Bag, config: PlayConfig) -> int:
    """Bag time [ns] playing starts at; BagError if `start_offset` is past the end."""
    t_start = bag.start_ns + int(round(config.start_offset * 1e9))
    if config.start_offset > 0.0 and t_start > bag.end_ns:
        raise BagError(f'start_offset {config.start_offset} s is past the end of bag '
                       f'{bag.path} ({bag.duration:.3f} s long)')
    return t_start


def play_events(bag: Bag, config: PlayConfig, topics: Optional[Sequence[str]] = None
                ) -> Iterator[Event]:
    """The time line of a play: messages and clock ticks, in offset order.

    `topics` defaults to the topics of :func:`play_selection` (no command topic unless
    ``config.include_commands``). Endless with ``config.loop`` (and
    at least one message to play).
    """
    topics = play_selection(bag, config)[0] if topics is None else list(topics)
    t_start = start_time(bag, config)
    base = 0.0
    while True:
        msgs = (Event(base + (t - t_start) * 1e-9 / config.rate, topic, t, raw)
                for topic, t, raw in bag.messages(topics, t_start))
        if config.clock_rate > 0.0:
            ticks = clock_ticks(t_start, bag.end_ns, config.rate, config.clock_rate, base)
            stream = _merge(msgs, ticks)
        else:
            stream = msgs
        n, first, last = 0, None, None
        for ev in stream:
            if not ev.is_clock_tick:
                n += 1
                first = ev.t_ns if first is None else first
                last = ev.t_ns
            yield ev
        if not config.loop or n == 0:
            return
        # the next pass starts one mean message interval after the last message
        gap = (last - first) / (n - 1) if n > 1 else 0.0
        base += (last - t_start + gap) * 1e-9 / config.rate


def _merge(a: Iterator[Event], b: Iterator[Event]) -> Iterator[Event]:
    """Merge two offset-ordered event streams (messages first on a tie)."""
    na, nb = next(a, None), next(b, None)
    while na is not None or nb is not None:
        if nb is None or (na is not None and na.offset <= nb.offset):
            yield na
            na = next(a, None)
        else:
            yield nb
            nb = next(b, None)
