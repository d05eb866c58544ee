"""Subscriptions that deserialize in the node, so that a message the middleware cannot read
is counted and logged by the node instead of dropped in silence.

A typed rclpy subscription drops a sample that does not deserialize (random bytes
published as raw CDR, a truncated message) inside its take: the node never hears of it,
and rcutils prints an "error state is being overwritten" block on its stderr.
:func:`checked_subscription` subscribes raw instead and deserializes each message itself:
one that does not deserialize goes to ``on_malformed(error)`` (the node counts it and logs
a line) and the node goes on.

(Not cured here, nor in any node: with Fast DDS on Jazzy, one zero-length payload
published raw on a topic, ``publisher.publish(b'')``, stops every reliable subscription of
the topic from receiving anything after it; best-effort ones go on. ``pp bench
reliability`` found it; its fuzz sends no zero-length payloads.)
"""

from typing import Callable

from rclpy.node import Node
from rclpy.serialization import deserialize_message


def checked_subscription(node: Node, msg_type, topic: str, callback: Callable,
                         qos, on_malformed: Callable[[Exception], None],
                         with_info: bool = False):
    """``node.create_subscription(msg_type, topic, callback, qos)``, deserialized here:
    ``on_malformed(exc)`` for a message that is no ``msg_type``. ``with_info``: the
    callback takes (msg, info), the middleware's message info (``received_timestamp``,
    ``source_timestamp`` [ns], ...)."""
    def take(raw: bytes, *info) -> None:
        try:
            msg = deserialize_message(raw, msg_type)
        except Exception as exc:   # noqa: B902  rclpy raises its own error types here
            on_malformed(exc)
            return
        callback(msg, *info)

    # rclpy passes the message info only to a callback that cannot bind one argument alone
    return node.create_subscription(msg_type, topic,
                                    (lambda raw, info: take(raw, info)) if with_info else take,
                                    qos, raw=True)
