"""The one `main()` of every pp node (ros2/demos talker.py, shared/STYLE.md)."""

import contextlib
import signal
import sys
import threading
from typing import Callable, Optional, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

#: set once SIGINT or SIGTERM arrived: a take it interrupts is no error then
_interrupted = threading.Event()


class BadConfiguration(ValueError):
    """A start-up parameter is invalid and the node cannot run: the node logs the one
    line saying why and raises this; `run_node` then exits with code 2, no traceback."""


@contextlib.contextmanager
def start_up_checks(node: Node):
    """Declare and check a node's start-up parameters inside this block: a ValueError or
    an rclpy ParameterException is logged as one FATAL line and becomes BadConfiguration
    (exit 2 through `run_node`)."""
    try:
        yield
    except (ValueError, ParameterException) as exc:
        line = f'bad configuration: {exc}'.replace('\n', ' ')
        node.get_logger().fatal(line)
        raise BadConfiguration(line) from exc


def _on_interrupt(signum, frame):
    _interrupted.set()
    raise KeyboardInterrupt


def run_node(make_node: Callable[[], Node], args: Optional[Sequence[str]] = None) -> None:
    """Init rclpy, spin the node `make_node()` builds until Ctrl-C or shutdown, clean up.

    SIGTERM (what a launcher or `kill` sends) ends the node as SIGINT does: the node is
    destroyed, rclpy shut down, and the process exits 0. A node that refuses its
    configuration with BadConfiguration (after logging why) exits 2.

    SIGINT can land inside a message take, where pybind11 turns the KeyboardInterrupt
    into a RuntimeError ("Unable to convert call argument"); rclpy may not yet count as
    shut down then. A Python-level SIGINT/SIGTERM handler, installed before rclpy chains
    its own to it, records the interrupt, so that such a RuntimeError ends the node cleanly; any
    other RuntimeError is raised.
    """
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _on_interrupt)
    rclpy.init(args=args)
    node = None
    bad = False
    try:
        node = make_node()
        rclpy.spin(node)
    except BadConfiguration:
        bad = True             # the node has logged the one line saying why
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if rclpy.ok() and not _interrupted.is_set():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if bad:
        sys.exit(2)
