"""A rosbag2 bag writer for raw CDR bytes (MCAP storage), safe against SIGKILL.

`BagWriter` wraps rosbags' `Writer` (rosbag2 format version 9, MCAP storage): topics are
added with their message type and the QoS their publishers offer (stored in metadata.yaml
and in the MCAP channel metadata as `offered_qos_profiles`, as `ros2 bag record` does),
messages are written as the serialized bytes they arrived as, never deserialized.

rosbags closes an MCAP chunk only when it reaches 1 MiB, and writes the summary and
footer only on `close()`: a recorder killed before that would leave at most the chunks
closed so far on disk. `BagWriter` closes the pending chunk and flushes the file every
`chunk_period` seconds of data (and on `flush_due` when data stops), so a killed bag loses
at most the last `chunk_period` seconds; `pp_bag.recover.recover` makes such a bag
readable again. The one place that reaches into rosbags' storage writer for this is
`_McapChunks`, and `test_bag_writer.py` fails if rosbags changes what it relies on.
"""

from pathlib import Path
from typing import Dict, Iterable, Optional

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from pp_bag.typestore import ensure_type, typestore

_NS = 1_000_000_000


def qos_from_profile(profile) -> Qos:
    """A rosbags `Qos` from an rclpy `QoSProfile` (or anything with its attributes).

    The policies' integer values are the rmw ones, which rosbags' enums share; durations
    are `rclpy.duration.Duration`s (`.nanoseconds`) or plain nanoseconds.
    """
    def ns_time(value) -> QosTime:
        ns = int(getattr(value, 'nanoseconds', value))
        return QosTime(*divmod(ns, _NS))

    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)),
               QosDurability(int(profile.durability)), ns_time(profile.deadline),
               ns_time(profile.lifespan), QosLiveliness(int(profile.liveliness)),
               ns_time(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


class _McapChunks:
    """The pending chunk of rosbags' MCAP storage writer (`rosbags.rosbag2.storage_mcap.
    McapWriter`, rosbags 0.11): `chunk.msgs` (messages of the pending chunk by channel),
    `close_chunk()` (writes it and its message indexes to the file) and `bio` (the file).
    Checked when a bag is opened, so that a rosbags that changes these fails loudly."""

    def __init__(self, storage):
        missing = [name for name in ('chunk', 'close_chunk', 'bio') if not hasattr(storage, name)]
        if missing or not hasattr(storage.chunk, 'msgs') or not hasattr(storage.bio, 'flush'):
            raise RuntimeError(f'rosbags MCAP writer {type(storage).__name__} lacks '
                               f'{missing or ["chunk.msgs / bio.flush"]}: BagWriter needs '
                               f'updating for this rosbags version')
        self.storage = storage

    def pending(self) -> bool:
        """Whether the pending chunk holds messages."""
        return bool(self.storage.chunk.msgs)

    def close(self) -> bool:
        """Close the pending chunk (if it holds messages) and flush the file to the OS."""
        closed = self.pending()
        if closed:
            self.storage.close_chunk()
        self.storage.bio.flush()
        return closed


class BagWriter:
    """Write raw CDR messages into a new rosbag2 bag directory (MCAP storage).

    `path` must not exist yet. `chunk_period` [s] is the longest span of message
    timestamps one MCAP chunk holds before it is closed and the file flushed.
    """

    def __init__(self, path, chunk_period: float = 0.5, store=None):
        if not chunk_period > 0.0:
            raise ValueError(f'chunk_period must be > 0 s, got {chunk_period!r}')
        self.path = Path(path)
        if self.path.exists():
            raise ValueError(f'bag directory {self.path} exists already (not overwriting)')
        self.chunk_period_ns = int(round(chunk_period * _NS))
        self.store = typestore() if store is None else store
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        try:
            self._writer.open()
        except WriterError as exc:
            raise ValueError(f'bag directory {self.path}: {exc}') from exc
        self._chunks = _McapChunks(self._writer.storage)
        self._chunks.close()            # the MCAP header on disk: a bag from the start
        self._connections: Dict[str, object] = {}
        self._types: Dict[str, str] = {}
        self._written: Dict[str, int] = {}
        self._chunk_start: Optional[int] = None
        #: chunks closed so far (by the chunk period, by rosbags at 1 MiB, by flush)
        self.chunks_closed = 0
        self.closed = False

    @property
    def mcap_path(self) -> Path:
        """The MCAP file of the bag."""
        return Path(self._chunks.storage.path)

    @property
    def topics(self) -> Dict[str, str]:
        """Topic -> message type of every topic added."""
        return dict(self._types)

    def add_topic(self, topic: str, msgtype: str, offered_qos: Iterable[Qos] = ()) -> None:
        """Add a topic of type `msgtype` (`pkg/msg/Name`) with its publishers' QoS.

        The message definition comes from the type store (pp_msgs and the installed
        interface packages are registered on demand). A topic is added once.
        """
        if self.closed:
            raise ValueError(f'bag {self.path} is closed')
        if topic in self._connections:
            raise ValueError(f'topic {topic!r} was added already (type {self._types[topic]})')
        ensure_type(self.store, msgtype)
        conn = self._writer.add_connection(topic, msgtype, typestore=self.store,
                                           offered_qos_profiles=list(offered_qos))
        self._connections[topic] = conn
        self._types[topic] = msgtype
        self._written[topic] = 0

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Write one serialized message of `topic` stamped `t_ns` [ns since the epoch]."""
        try:
            conn = self._connections[topic]
        except KeyError:
            raise ValueError(f'topic {topic!r} was not added to bag {self.path}') from None
        if self.closed:
            raise ValueError(f'bag {self.path} is closed')
        self._writer.write(conn, t_ns, data)
        self._written[topic] += 1
        if self._chunk_start is None:
            self._chunk_start = t_ns
        if not self._chunks.pending():     # rosbags closed the chunk (1 MiB): flush it
            self.chunks_closed += 1
            self.flush()
        elif t_ns - self._chunk_start >= self.chunk_period_ns:
            self.flush()

    def flush_due(self, now_ns: int) -> bool:
        """Close the pending chunk if its first message is `chunk_period` older than
        `now_ns` (call it periodically when messages may stop); True if it did."""
        if self._chunk_start is not None and now_ns - self._chunk_start >= self.chunk_period_ns:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Close the pending chunk now and flush the file."""
        if self._chunks.close():
            self.chunks_closed += 1
        self._chunk_start = None

    def written(self) -> Dict[str, int]:
        """Messages written so far per topic."""
        return dict(self._written)

    def close(self) -> Dict[str, int]:
        """Close the bag (summary, footer, metadata.yaml); returns messages written per
        topic. Closing twice is harmless."""
        if not self.closed:
            self.closed = True
            self._writer.close()
        return self.written()
