"""Relay node: republishes every message of one topic on another, as serialized bytes.

Like topic_tools' relay: the subscription is raw (CDR bytes) and the bytes are published
unchanged, so any message type works and nothing is deserialized.
"""

from rclpy.node import Node

from pp_common.diagnostics import Report
from pp_common.message_types import import_message
from pp_common.ros_node import run_node
from pp_common.ros_params import descriptor
from pp_common.ros_qos import RELIABLE_QOS


class RelayNode(Node):
    """Republish `input_topic` on `output_topic` (type `message_type`)."""

    def __init__(self):
        super().__init__('relay')
        self.declare_parameter('input_topic', 'in', descriptor('topic to read', read_only=True))
        self.declare_parameter('output_topic', 'out', descriptor('topic to write',
                                                                 read_only=True))
        self.declare_parameter('message_type', 'std_msgs/msg/String', descriptor(
            'message type of both topics, pkg/msg/Name', read_only=True))
        type_name = self.get_parameter('message_type').value
        msg_type = import_message(type_name)
        self.count = 0
        self.pub = self.create_publisher(msg_type, self.get_parameter('output_topic').value,
                                         RELIABLE_QOS)
        self.sub = self.create_subscription(msg_type, self.get_parameter('input_topic').value,
                                            self.on_message, RELIABLE_QOS, raw=True)
        self.get_logger().info(f'relaying {type_name}: {self.sub.topic_name} -> '
                               f'{self.pub.topic_name}')

    def diagnostics(self) -> Report:
        """The node's 1 Hz diagnostics (pp_common.ros_diagnostics)."""
        return Report(counts={'relayed': self.count})

    def on_message(self, data: bytes):
        self.count += 1
        self.pub.publish(data)


def main(args=None):
    run_node(RelayNode, args)


if __name__ == '__main__':
    main()
