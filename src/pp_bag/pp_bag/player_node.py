"""Player node: replays a rosbag2 bag into the live graph with its original timing.

Like `ros2 bag play`: every message is published as the raw CDR bytes it was recorded as
(nothing deserialized), with the QoS its publishers offered when it was recorded, at its
recorded time since the start scaled by `rate` (pp_bag.replay has the time line).
`topics` picks topics (empty = all but the command topics: strike goals, racket pose and
twist, pp_bag.replay.COMMAND_TOPICS, which `include_commands` puts back with a warning, and
those of `exclude_topics`, always left out; the topics left out are logged at start with
why), `start_offset` skips the start, `loop` plays again
and again, `clock` publishes /clock from the bag time at `clock_rate` Hz for nodes with
use_sim_time (a bag that holds /clock replays its own instead, unless /clock is left out
of `topics`), `wait_for` names topics whose subscribers must be matched before playing
starts (`wait_timeout`). Topics are renamed with ROS remapping (`-r ball/detections:=x`).
At the end (not looping) it logs per topic the messages published and exits 0; a bad
parameter or bag stops it at start with one FATAL line naming it and exit 2
(pp_common.ros_node's start-up check).

    python -m pp_bag.player_node --ros-args -p bag:=DIR -p rate:=2.0
"""

import threading
import time

from builtin_interfaces.msg import Time
import rclpy
import rclpy.logging
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from pp_bag.replay import (Bag, BagError, CLOCK_TOPIC, open_bag, play_events,
                           play_selection, PlayConfig, ReplayQos, resolve_topic, start_time)
from pp_common.diagnostics import Report
from pp_common.message_types import import_message
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import descriptor, string_array

#: exit status of the last player in this process (main() exits with it)
_STATUS = {'code': 0}


def qos_profile(q: ReplayQos) -> QoSProfile:
    """A ReplayQos as an rclpy profile."""
    return QoSProfile(
        depth=q.depth, history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if q.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if q.transient_local
                    else DurabilityPolicy.VOLATILE))


#: [s] the longest wait at the end of a play for reliable subscribers' acknowledgements
ACK_WAIT = 2.0


class PlayerNode(Node):
    """Publishes a bag's messages at their recorded times, then shuts down."""

    def __init__(self):
        super().__init__('player')
        with start_up_checks(self):
            self._start()
        self._thread = threading.Thread(target=self._run, name='player', daemon=True)
        self._thread.start()

    def _start(self):
        """Parameters, the bag, the publishers (BagError or ValueError names a bad one)."""
        ro = dict(read_only=True)
        self.declare_parameter('bag', '', descriptor('bag directory to play', **ro))
        self.declare_parameter('rate', 1.0, descriptor(
            'playback speed factor (2.0 = twice as fast)', float_range=(0.001, 1000.0), **ro))
        self.declare_parameter('loop', False, descriptor('play again at the end', **ro))
        self.declare_parameter('topics', Parameter.Type.STRING_ARRAY, descriptor(
            'topics to play; empty = all but the command topics and exclude_topics', **ro))
        self.declare_parameter('exclude_topics', Parameter.Type.STRING_ARRAY, descriptor(
            'topics never played (besides the command topics)', **ro))
        self.declare_parameter('include_commands', False, descriptor(
            'play the command topics (strike goals, racket pose and twist) too: a live '
            'driver would execute them (warned at start)', **ro))
        self.declare_parameter('start_offset', 0.0, descriptor(
            'skip this much of the bag from its start [s]', float_range=(0.0, 1.0e6), **ro))
        self.declare_parameter('clock', False, descriptor(
            'publish /clock from the bag time (for nodes with use_sim_time)', **ro))
        self.declare_parameter('clock_rate', 100.0, descriptor(
            '/clock ticks per second of wall time [Hz]', float_range=(0.1, 10000.0), **ro))
        self.declare_parameter('wait_for', Parameter.Type.STRING_ARRAY, descriptor(
            'topics whose subscribers must be matched before playing', **ro))
        self.declare_parameter('wait_timeout', 30.0, descriptor(
            'longest wait for the `wait_for` subscribers [s]; 0 = no limit',
            float_range=(0.0, 1.0e6), **ro))
        self.declare_parameter('delay', 0.0, descriptor(
            'pause after the wait before the first message [s]',
            float_range=(0.0, 3600.0), **ro))
        g = self.get_parameter
        path = g('bag').value
        if not path:
            raise ValueError('parameter bag: give the bag directory (-p bag:=DIR)')
        self.bag: Bag = open_bag(path)
        self.config = PlayConfig(rate=g('rate').value, loop=g('loop').value,
                                 topics=tuple(t for t in string_array(self, 'topics') if t),
                                 start_offset=g('start_offset').value,
                                 exclude=tuple(t for t in string_array(self, 'exclude_topics')
                                               if t),
                                 include_commands=g('include_commands').value)
        self.topics, left_out = play_selection(self.bag, self.config)
        if left_out:
            self.get_logger().info('left out: ' + '; '.join(
                f'{name} ({why})' for name, why in left_out.items()))
        if self.config.include_commands:
            self.get_logger().warning(
                'include_commands: the command topics are played; a live driver would '
                'execute them')
        start_time(self.bag, self.config)       # refuse an offset past the end now
        gen_clock = g('clock').value and resolve_topic(CLOCK_TOPIC, self.topics) is None
        if g('clock').value and not gen_clock:
            self.get_logger().info('the bag holds /clock: replaying it as recorded')
        if gen_clock:
            self.config.clock_rate = g('clock_rate').value
        self.bag.check_types(self.topics)       # no bytes of another definition
        self.pubs = {}
        for name in self.topics:
            info = self.bag.topics[name]
            self.pubs[name] = self.create_publisher(import_message(info.msgtype), name,
                                                    qos_profile(info.qos))
        if gen_clock:
            from rosgraph_msgs.msg import Clock
            self._clock_msg = Clock
            self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, 10)
        self.wait_for = []
        for name in string_array(self, 'wait_for'):
            if not name:
                continue
            full = resolve_topic(name, self.pubs)
            if full is None:
                raise BagError(f'parameter wait_for: {name!r} is not a played topic '
                               f'({", ".join(self.topics)})')
            self.wait_for.append(full)
        self.wait_timeout = g('wait_timeout').value
        self.delay = g('delay').value
        self.counts = {name: 0 for name in self.topics}
        self.max_lag = 0.0
        self._stop = threading.Event()
        self.get_logger().info(
            f'playing {self.bag.path} ({self.bag.duration:.3f} s, '
            f'{self.bag.message_count} messages) at rate {self.config.rate}: '
            + ', '.join(f'{self.pubs[n].topic_name} ({self.bag.topics[n].count})'
                        for n in self.topics))

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics): the most a message
        was sent after its recorded time so far."""
        return Report(counts={'published': sum(self.counts.values())},
                      latency_ms={'max_lag': 1e3 * self.max_lag},
                      values={'bag': str(self.bag.path)})

    def _wait_for_subscribers(self) -> bool:
        deadline = (time.monotonic() + self.wait_timeout) if self.wait_timeout > 0 else None
        for name in self.wait_for:
            pub = self.pubs[name]
            while pub.get_subscription_count() == 0:
                if deadline is not None and time.monotonic() > deadline:
                    self.get_logger().error(
                        f'no subscriber matched {pub.topic_name} within '
                        f'{self.wait_timeout:.1f} s (wait_for)')
                    return False
                if self._stop.wait(0.01):
                    return False
        if self.wait_for:
            self.get_logger().info('subscribers matched: ' + ', '.join(self.wait_for))
        return True

    def _run(self):
        try:
            if not self._wait_for_subscribers():
                _STATUS['code'] = 1
                return
            if self.delay > 0 and self._stop.wait(self.delay):
                return
            self._play()
            self._wait_for_acks()
            if not self._stop.is_set():
                self.get_logger().info(
                    f'done (largest lag behind the schedule {self.max_lag * 1e3:.1f} ms): '
                    + ', '.join(f'{self.pubs[n].topic_name}: published {c}'
                                for n, c in self.counts.items()))
        except Exception as exc:    # reported, then the node ends with 1
            self.get_logger().error(f'playing {self.bag.path} failed: {exc}')
            _STATUS['code'] = 1
        finally:
            if not self._stop.is_set():
                rclpy.try_shutdown(context=self.context)

    def _wait_for_acks(self) -> None:
        """Before the node ends: every reliable subscriber has acknowledged the last
        messages, or ACK_WAIT has passed (a writer that exits at once can take the tail of
        a play with it for a subscriber that is slow to read)."""
        deadline = time.monotonic() + ACK_WAIT
        for pub in self.pubs.values():
            left = deadline - time.monotonic()
            if left <= 0.0 or self._stop.is_set():
                return
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))

    def _play(self):
        t0 = time.monotonic()
        for ev in play_events(self.bag, self.config, self.topics):
            lag = time.monotonic() - t0 - ev.offset
            if lag < 0 and self._stop.wait(-lag):
                return
            if self._stop.is_set():
                return
            self.max_lag = max(self.max_lag, lag)
            if ev.is_clock_tick:
                self.clock_pub.publish(self._clock_msg(clock=Time(
                    sec=ev.t_ns // 1_000_000_000, nanosec=ev.t_ns % 1_000_000_000)))
            else:
                self.pubs[ev.topic].publish(ev.raw)
                self.counts[ev.topic] += 1

    def destroy_node(self):
        interrupted = self._thread.is_alive()
        self._stop.set()
        if interrupted and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        if interrupted:
            # after Ctrl-C the context is shut down: log without the node's rosout
            rclpy.logging.get_logger(f'{self.get_name()}.summary').info(
                'stopped: ' + ', '.join(f'{self.pubs[n].topic_name}: published {c}'
                                        for n, c in self.counts.items()))
        self.bag.close()
        return super().destroy_node()


def main(args=None):
    run_node(PlayerNode, args)         # a bad parameter or bag: exit 2 there
    raise SystemExit(_STATUS['code'])


if __name__ == '__main__':
    main()
