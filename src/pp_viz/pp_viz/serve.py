"""The live graph to Foxglove without a ROS bridge: a foxglove-sdk WebSocket server.

    ./pp viz serve [--host 127.0.0.1] [--port 8765]
    python -m pp_viz.serve --ros-args -p port:=8765

Every `discovery_period` s the node lists the topics of the graph; each selected topic
with a publisher (and one type) is advertised to Foxglove as a channel with message
encoding `cdr` and a `ros2msg` schema: the message definition with its dependencies after
`MSG: pkg/Name` separator lines, the text rosbag2 stores in a bag (`pp_bag.typestore`, so
the live view and a recorded bag describe a type alike). Topics are subscribed over DDS
only while a Foxglove client subscribes to their channel (raw: the CDR bytes are
forwarded as they came, never deserialized), with a QoS their publishers can serve
(`pp_bag.recorder_node.subscription_qos`: best effort if any publisher is, transient
local if all are). A latched topic (viz/markers, /tf_static, camera_info) is subscribed
anew for each client that joins, so that its publishers send their last message again.
Each message is logged with its receive time (system clock) as the Foxglove log time.

The server binds `host` (default 127.0.0.1, this machine only); any other address is
refused unless `allow_remote` is true (Foxglove's protocol has no authentication).
"""

import ipaddress
import queue
import time
from dataclasses import dataclass
from typing import Dict, List, Optional

import foxglove
from foxglove import Channel, Schema
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy

from pp_bag.recorder_node import selected, subscription_qos
from pp_bag.typestore import ensure_type, typestore
from pp_common.message_types import import_message
from pp_common.diagnostics import Report
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import descriptor

DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765
#: the schema encoding of ROS 2 .msg definition text (as rosbag2 and foxglove_bridge)
SCHEMA_ENCODING = 'ros2msg'
#: the message encoding of the forwarded bytes
MESSAGE_ENCODING = 'cdr'


def check_host(host: str, allow_remote: bool) -> str:
    """`host` if the server may bind it: a loopback address or `localhost`, any address
    with `allow_remote`; ValueError says why not."""
    if not host:
        raise ValueError('host: empty (give an address to bind, e.g. 127.0.0.1)')
    if allow_remote or host == 'localhost':
        return host
    try:
        loopback = ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        raise ValueError(f'host {host}: not a loopback address; serving other machines '
                         f'needs allow_remote (pp viz serve --allow-remote): the Foxglove '
                         f'protocol has no authentication')
    return host


def check_port(port: int) -> int:
    """`port` if it is a TCP port (0: one the system chooses); ValueError otherwise."""
    if not 0 <= int(port) <= 65535:
        raise ValueError(f'port {port}: not within 0-65535')
    return int(port)


def ros2msg_schema(type_name: str) -> Schema:
    """The Foxglove schema of a ROS 2 message type (`pkg/msg/Name`): its definition text
    with dependencies, as rosbag2 writes it; ValueError names an unknown type."""
    store = typestore()
    ensure_type(store, type_name)
    text, _ = store.generate_msgdef(type_name, ros_version=2)
    return Schema(name=type_name, encoding=SCHEMA_ENCODING, data=text.encode('utf-8'))


class ClientRequests:
    """The subscribe and unsubscribe requests of Foxglove clients, handed from the
    server's thread to the node's executor (a foxglove-sdk `ServerListener`)."""

    def __init__(self, wake=None):
        self.pending: 'queue.SimpleQueue' = queue.SimpleQueue()
        self.wake = wake

    def on_subscribe(self, client, channel) -> None:
        self._put(client.id, channel.id, True)

    def on_unsubscribe(self, client, channel) -> None:
        self._put(client.id, channel.id, False)

    def _put(self, client_id: int, channel_id: int, subscribed: bool) -> None:
        self.pending.put((client_id, channel_id, subscribed))
        if self.wake is not None:
            self.wake()

    def take(self) -> List[tuple]:
        """The requests since the last take: (client id, channel id, subscribed)."""
        out = []
        while True:
            try:
                out.append(self.pending.get_nowait())
            except queue.Empty:
                return out


@dataclass
class Forwarded:
    """One topic of the graph advertised as a Foxglove channel."""

    topic: str
    type_name: str
    channel: Channel
    clients: set
    subscription: object = None
    latched: bool = False
    received: int = 0


class ServeNode(Node):
    """Serve the graph's topics to Foxglove clients over a WebSocket (foxglove-sdk)."""

    def __init__(self):
        super().__init__('viz_serve')
        ro = {'read_only': True}
        params = [
            ('host', DEFAULT_HOST, descriptor(
                'address the WebSocket server binds (loopback unless allow_remote)', **ro)),
            ('port', DEFAULT_PORT, descriptor('TCP port of the server (0: any free port)',
                                              int_range=(0, 65535), **ro)),
            ('allow_remote', False, descriptor(
                'allow a host other than a loopback address (clients on other machines; '
                'the protocol has no authentication)', **ro)),
            ('topics', Parameter.Type.STRING_ARRAY, descriptor(
                'topics served (names or fnmatch patterns); empty: every topic but '
                '/rosout and /parameter_events', **ro)),
            ('exclude', Parameter.Type.STRING_ARRAY, descriptor(
                'topics never served (names or fnmatch patterns)', **ro)),
            ('discovery_period', 0.5, descriptor(
                'period [s] of the search for new topics', float_range=(0.05, 60.0), **ro)),
            ('depth', 10, descriptor('history depth of each subscription',
                                     int_range=(1, 10000), **ro)),
        ]
        self.forwarded: Dict[str, Forwarded] = {}
        self._by_channel: Dict[int, Forwarded] = {}
        self._skipped = set()
        self.server = None
        with start_up_checks(self):
            for name, default, desc in params:
                self.declare_parameter(name, default, desc)
            g = self.get_parameter
            host = check_host(g('host').value, g('allow_remote').value)
            port = check_port(g('port').value)
            self.topics = self._strings('topics')
            self.exclude = self._strings('exclude')
            self.depth = g('depth').value
            self._wake = self.create_guard_condition(self.apply_requests)
            self.requests = ClientRequests(self._wake.trigger)
            self.foxglove_context = foxglove.Context()
            try:
                self.server = foxglove.start_server(
                    name='pp', host=host, port=port, server_listener=self.requests,
                    context=self.foxglove_context)
            except Exception as exc:      # noqa: BLE001: the SDK's error of a bind
                raise ValueError(f'port {port}: cannot serve on {host}: {exc}') from exc
        self.url = f'ws://{host}:{self.server.port}'
        self._discovery = self.create_timer(g('discovery_period').value, self.discover)
        self.get_logger().info(f'serving the graph to Foxglove on {self.url}')
        self.discover()

    def _strings(self, name: str) -> List[str]:
        empty = Parameter(name, Parameter.Type.STRING_ARRAY, [])
        ns = self.get_namespace().rstrip('/')
        out = []
        for item in self.get_parameter_or(name, empty).value or []:
            if item:
                out.append(item if item.startswith('/') else f'{ns}/{item}')
        return out

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics)."""
        entries = list(self.forwarded.values())
        return Report(counts={'forwarded': sum(e.received for e in entries),
                              'channels': len(entries),
                              'subscribed': sum(e.subscription is not None for e in entries)})

    def discover(self) -> None:
        """Advertise every selected topic that has publishers and no channel yet."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.forwarded or topic in self._skipped \
                    or not selected(topic, self.topics, self.exclude):
                continue
            if not self.count_publishers(topic):
                continue
            if len(types) != 1:
                self.get_logger().warning(f'{topic}: not served, it has several types '
                                          f'{types}')
                self._skipped.add(topic)
                continue
            self._advertise(topic, types[0])

    def _advertise(self, topic: str, type_name: str) -> None:
        try:
            import_message(type_name)
            schema = ros2msg_schema(type_name)
        except ValueError as exc:
            self._skipped.add(topic)
            self.get_logger().error(f'{topic}: not served: {exc}')
            return
        channel = Channel(topic, schema=schema, message_encoding=MESSAGE_ENCODING,
                          context=self.foxglove_context)
        entry = Forwarded(topic, type_name, channel, set())
        self.forwarded[topic] = entry
        self._by_channel[channel.id()] = entry
        self.get_logger().info(f'advertised {topic} ({type_name})')

    def apply_requests(self) -> None:
        """Subscribe a topic over DDS while a client subscribes to its channel; a latched
        topic anew for each client that joins (its last message sent again)."""
        for client_id, channel_id, subscribed in self.requests.take():
            entry = self._by_channel.get(channel_id)
            if entry is None:
                continue
            if subscribed:
                entry.clients.add(client_id)
                if entry.subscription is None or entry.latched:
                    self._subscribe(entry)
            else:
                entry.clients.discard(client_id)
                if not entry.clients:
                    self._unsubscribe(entry)

    def _subscribe(self, entry: Forwarded) -> None:
        self._unsubscribe(entry)
        offered = [info.qos_profile for info in self.get_publishers_info_by_topic(entry.topic)]
        qos = subscription_qos(offered, self.depth)
        entry.latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        entry.subscription = self.create_subscription(
            import_message(entry.type_name), entry.topic,
            lambda data, e=entry: self.on_message(e, data), qos, raw=True)

    def _unsubscribe(self, entry: Forwarded) -> None:
        if entry.subscription is not None:
            self.destroy_subscription(entry.subscription)
            entry.subscription = None

    def on_message(self, entry: Forwarded, data: bytes) -> None:
        """Hot path: the CDR bytes to the channel, stamped with the receive time."""
        entry.received += 1
        entry.channel.log(data, log_time=time.time_ns())

    def destroy_node(self):
        if self.server is not None:
            self.server.stop()
            self.server = None
        for entry in self.forwarded.values():
            entry.channel.close()
        return super().destroy_node()


def serve(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, allow_remote: bool = False,
          ros_args: Optional[List[str]] = None) -> None:
    """Run the node in this process until Ctrl-C or SIGTERM (`pp viz serve`)."""
    args = ['viz_serve', '--ros-args', '-p', f'host:={host}', '-p', f'port:={port}',
            '-p', f'allow_remote:={str(allow_remote).lower()}'] + list(ros_args or [])
    run_node(ServeNode, args)


def main(args=None):
    run_node(ServeNode, args)


if __name__ == '__main__':
    main()
