"""The serve node: the graph's topics to Foxglove clients over foxglove-sdk's WebSocket
server (`pp viz serve`; the module doc of :mod:`pp_viz.serve` says how)."""

import time
from typing import Dict, List, Optional

import foxglove
from foxglove import Channel
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy

from pp_bag.ros_topics import selected, subscription_qos, topic_selectors
from pp_common.diagnostics import Report
from pp_common.message_types import import_message
from pp_common.ros_node import run_node, start_up_checks
from pp_common.ros_params import descriptor, string_array
from pp_viz.serve import (check_host, check_port, ClientRequests, DEFAULT_HOST, DEFAULT_PORT,
                          Forwarded, MESSAGE_ENCODING, ros2msg_schema)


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
            self.topics = topic_selectors(self, string_array(self, 'topics'))
            self.exclude = topic_selectors(self, string_array(self, 'exclude'))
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
