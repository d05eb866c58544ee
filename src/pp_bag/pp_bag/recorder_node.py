"""Recorder node: topics of the graph into a rosbag2 bag (MCAP), as raw CDR bytes.

    python -m pp_bag.recorder_node --ros-args -p output:=session1 \
        -p exclude:="['/camera*/image_raw']"

Like `ros2 bag record`: every topic of the graph (or the `topics` chosen), discovered every
`discovery_period` s as publishers appear, is subscribed raw with a QoS its publishers can
serve (best effort if any publisher is, else reliable; transient local only if all are;
keep last `depth`), and each message is appended to the bag with its receive time (system
clock) without being deserialized. The offered QoS of the publishers and the message
definitions are stored in the bag (`pp_bag.writer`). On shutdown (Ctrl-C, SIGTERM,
destroy) the bag is closed, one line per topic `TOPIC: received N, written M` is logged
and the same written to `recording.json` in the bag directory. A recorder killed with
SIGKILL leaves the chunks flushed every `chunk_period` s; `pp_bag.recover.recover`
makes that bag readable.
"""

import time
from typing import Dict

import rclpy.logging
from rclpy.node import Node
from rclpy.parameter import Parameter

from pp_bag.ros_topics import selected, subscription_qos, topic_selectors
from pp_bag.writer import BagWriter, qos_from_profile
from pp_common.diagnostics import Report
from pp_common.message_types import import_message
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import descriptor, string_array
from pp_common.jsonio import write_json


class RecorderNode(Node):
    """Record topics of the graph into the bag directory `output`."""

    def __init__(self):
        super().__init__('recorder')
        ro = {'read_only': True}
        params = [
            ('output', '', descriptor('bag directory to create (must not exist yet)', **ro)),
            ('topics', Parameter.Type.STRING_ARRAY, descriptor(
                'topics to record (names or fnmatch patterns); empty: every topic but '
                '/rosout and /parameter_events', **ro)),
            ('exclude', Parameter.Type.STRING_ARRAY, descriptor(
                'topics never recorded (names or fnmatch patterns), e.g. image topics', **ro)),
            ('chunk_period', 0.5, descriptor(
                'longest span of data [s] held in memory before the MCAP chunk is closed '
                'and the file flushed (lost at most on SIGKILL)', float_range=(0.01, 60.0),
                **ro)),
            ('discovery_period', 0.5, descriptor(
                'period [s] of the search for new topics and publishers',
                float_range=(0.05, 60.0), **ro)),
            ('depth', 1000, descriptor('history depth of each subscription',
                                       int_range=(1, 100000), **ro)),
        ]
        with start_up_checks(self):
            for name, default, desc in params:
                self.declare_parameter(name, default, desc)
            self._configure()
        self.received: Dict[str, int] = {}
        self._subs = {}
        self._closed = False
        self._discovery = self.create_timer(self.discovery_period, self.discover)
        self._flusher = self.create_timer(max(0.01, self.chunk_period / 2.0), self.flush_due)
        excluding = f'; excluding {", ".join(self.exclude)}' if self.exclude else ''
        self.get_logger().info(f'recording into {self.writer.path} '
                               f'({", ".join(self.topics) or "every topic"}{excluding})')
        self.discover()

    def _configure(self):
        g = self.get_parameter
        output = g('output').value
        if not output:
            raise ValueError('output: no bag directory given (-p output:=DIR)')
        self.topics = topic_selectors(self, string_array(self, 'topics'))
        self.exclude = topic_selectors(self, string_array(self, 'exclude'))
        self.chunk_period = g('chunk_period').value
        self.discovery_period = g('discovery_period').value
        self.depth = g('depth').value
        try:
            self.writer = BagWriter(output, chunk_period=self.chunk_period)
        except (ValueError, OSError) as exc:
            raise ValueError(f'output {output!r}: {exc}') from exc

    def discover(self):
        """Subscribe to every selected topic that has publishers and no subscription yet."""
        if self._closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or not selected(topic, self.topics, self.exclude):
                continue
            offered = self.get_publishers_info_by_topic(topic)
            if not offered:
                continue
            if len(types) != 1:
                self.get_logger().warning(f'{topic}: skipped, it has several types {types}',
                                          once=True)
                continue
            self._subscribe(topic, types[0], offered)

    def _subscribe(self, topic: str, type_name: str, offered):
        profiles = [info.qos_profile for info in offered]
        try:
            msg_type = import_message(type_name)
            self.writer.add_topic(topic, type_name, [qos_from_profile(p) for p in profiles])
        except ValueError as exc:
            self._subs[topic] = None            # do not try again at each discovery
            self.get_logger().error(f'{topic}: not recorded: {exc}')
            return
        stored = self.writer.store.hash_rihs01(type_name)
        hashes = {str(getattr(info, 'topic_type_hash', stored)) for info in offered}
        if hashes - {stored}:
            self.get_logger().warning(
                f'{topic}: type hash of the publishers {sorted(hashes)} differs from the '
                f'definition stored in the bag ({stored}): the installed {type_name} '
                f'may not be the one they use')
        self.received[topic] = 0
        qos = subscription_qos(profiles, self.depth)
        self._subs[topic] = self.create_subscription(
            msg_type, topic, lambda data, t=topic: self.on_message(t, data), qos, raw=True)
        self.get_logger().info(f'recording {topic} ({type_name}, '
                               f'{qos.reliability.name.lower()}, '
                               f'{qos.durability.name.lower()})')

    def on_message(self, topic: str, data: bytes):
        """Hot path: count, append the bytes with the receive time; nothing deserialized."""
        self.received[topic] += 1
        if not self._closed:
            try:
                self.writer.write(topic, time.time_ns(), data)
            except OSError as exc:              # disk full, ...: counted as not written
                self.get_logger().error(f'{topic}: cannot write to the bag: {exc}',
                                        throttle_duration_sec=5.0)

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics)."""
        return Report(counts={'received': sum(self.received.values()),
                              'topics': len(self._subs)},
                      warning='the bag is closed' if self._closed else '')

    def flush_due(self):
        """Close the pending chunk once it is `chunk_period` old, even if data stopped."""
        if not self._closed:
            self.writer.flush_due(time.time_ns())

    def close(self) -> Dict[str, dict]:
        """Close the bag; log and write recording.json (received vs written per topic)."""
        if self._closed:
            return {}
        self._closed = True
        written = self.writer.close()
        report = {t: {'type': self.writer.topics[t], 'received': self.received.get(t, 0),
                      'written': written.get(t, 0)} for t in sorted(written)}
        # after Ctrl-C rclpy has shut the context down: a logger without the node's rosout
        # publisher still prints, without an error line per message
        log = self.get_logger() if self.context.ok() else rclpy.logging.get_logger(
            f'{self.get_logger().name}.bag')
        for topic, r in report.items():
            log.info(f'{topic}: received {r["received"]}, written {r["written"]}')
        path = self.writer.path / 'recording.json'
        write_json(path, {'topics': report}, indent=2)
        log.info(f'bag closed: {self.writer.path} ({len(report)} topics, '
                 f'{sum(written.values())} messages)')
        return report

    def destroy_node(self):
        if hasattr(self, 'writer'):
            self.close()
        return super().destroy_node()


def main(args=None):
    run_node(RecorderNode, args)


if __name__ == '__main__':
    main()
