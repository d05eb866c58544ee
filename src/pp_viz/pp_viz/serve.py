"""The live graph to Foxglove without a ROS bridge: what the serve node
(:mod:`pp_viz.serve_node`) is built of, no rclpy: the address checks, the schema of a ROS
type, the clients' requests handed to the node, and one served topic.

    ./pp viz serve [--host 127.0.0.1] [--port 8765]
    python -m pp_viz.serve_node --ros-args -p port:=8765

Every `discovery_period` s the node lists the topics of the graph; each selected topic
with a publisher (and one type) is advertised to Foxglove as a channel with message
encoding `cdr` and a `ros2msg` schema: the message definition with its dependencies after
`MSG: pkg/Name` separator lines, the text rosbag2 stores in a bag (`pp_bag.typestore`, so
the live view and a recorded bag describe a type alike). Topics are subscribed over DDS
only while a Foxglove client subscribes to their channel (raw: the CDR bytes are
forwarded as they came, never deserialized), with a QoS their publishers can serve
(`pp_bag.ros_topics.subscription_qos`: best effort if any publisher is, transient
local if all are). A latched topic (viz/markers, /tf_static, camera_info) is subscribed
anew for each client that joins, so that its publishers send their last message again.
Each message is logged with its receive time (system clock) as the Foxglove log time.

The server binds `host` (default 127.0.0.1, this machine only); any other address is
refused unless `allow_remote` is true (Foxglove's protocol has no authentication).
"""

import ipaddress
import queue
from dataclasses import dataclass
from typing import List

from foxglove import Channel, Schema

from pp_bag.typestore import ensure_type, typestore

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
