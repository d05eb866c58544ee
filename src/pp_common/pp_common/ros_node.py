"""The one `main()` of every pp node (ros2/demos talker.py, shared/STYLE.md)."""

import contextlib
import ctypes
import faulthandler
import os
import signal
import sys
import threading
from typing import Callable, Optional, Sequence

import rclpy
import rclpy.logging
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

#: set once SIGINT or SIGTERM arrived: a take it interrupts is no error then
_interrupted = threading.Event()


class BadConfiguration(ValueError):
    """A start-up parameter or file is bad and the node cannot run: the one FATAL line
    saying why has been logged; `run_node` then exits with code 2, no traceback."""


#: what building a node raises for a bad parameter value (a ValueError of the node or its
#: core, an rclpy ParameterException: a value out of its range or of the wrong type) or a
#: bad or missing file (a ValueError of its reader, an OSError)
START_UP_ERRORS = (ValueError, ParameterException, OSError)
#: exit status of a node that refused its configuration (a usage error, as a CLI's 2)
EXIT_BAD_CONFIGURATION = 2


def _fatal(logger, exc: BaseException) -> BadConfiguration:
    line = f'bad configuration: {exc}'.replace('\n', ' ')
    logger.fatal(line)
    return BadConfiguration(line)


@contextlib.contextmanager
def start_up_checks(node: Node):
    """The start-up check of every node: a START_UP_ERRORS exception raised inside the
    block (where the node declares its parameters, reads its files and builds its core)
    is logged as one FATAL line under the node's name and becomes BadConfiguration (exit
    2 through `run_node`, which applies the same check to the whole building of the node,
    so that an error outside a node's own block ends the same way)."""
    try:
        yield
    except BadConfiguration:
        raise
    except START_UP_ERRORS as exc:
        raise _fatal(node.get_logger(), exc) from exc


def _logger_name(make_node: Callable[[], Node]) -> str:
    """The name to log under when building `make_node` failed before the node existed:
    its class name without `Node`, lower case (`SimNode` -> `sim`)."""
    name = getattr(make_node, '__name__', 'node')
    return (name[:-len('Node')] if name.endswith('Node') and name != 'Node' else name).lower()


def build_node(make_node: Callable[[], Node]) -> Node:
    """`make_node()` through the start-up check (see `start_up_checks`): a bad parameter
    or file raises BadConfiguration after its one FATAL line."""
    try:
        return make_node()
    except BadConfiguration:
        raise
    except START_UP_ERRORS as exc:
        raise _fatal(rclpy.logging.get_logger(_logger_name(make_node)), exc) from exc


#: environment variable a launcher sets to its pid (pp_bringup.processes)
LAUNCHER_PID = 'PP_LAUNCHER_PID'
#: prctl option: the signal the kernel sends when the parent thread exits (linux/prctl.h)
_PR_SET_PDEATHSIG = 1


def die_with_launcher() -> None:
    """Ask the kernel for SIGTERM when the launcher that started this process dies (it
    was killed with SIGKILL, say): the node then stops as on SIGTERM, no orphan is left.
    The launcher gone already (it died before the request): exit 1 at once. A variable
    inherited from further up (the parent is another process) is ignored."""
    launcher = os.environ.get(LAUNCHER_PID, '')
    if not launcher.isdigit() or not sys.platform.startswith('linux'):
        return
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
        prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() == int(launcher):
        return
    try:
        os.kill(int(launcher), 0)
    except ProcessLookupError:
        sys.exit(f'{LAUNCHER_PID}={launcher}: the launcher has exited; not starting')
    except PermissionError:
        pass
    prctl(_PR_SET_PDEATHSIG, 0, 0, 0, 0)        # not our launcher: no death signal


#: set once the node is being destroyed: a further signal must not cut that short
_cleaning = threading.Event()


#: a node still alive this long after its first stop signal dumps its threads' stacks
#: and exits (faulthandler's own thread, which needs no GIL): signals that come during the
#: clean-up are not raised, so a clean-up that hangs would otherwise never end
STOP_WATCHDOG_S = 20.0


def _on_interrupt(signum, frame):
    if not _interrupted.is_set():
        faulthandler.dump_traceback_later(STOP_WATCHDOG_S, exit=True)
    _interrupted.set()
    if not _cleaning.is_set():
        raise KeyboardInterrupt


#: set once `prepare` has run in this process (a warm spare prepares before its node)
_prepared = threading.Event()


def prepare(args: Optional[Sequence[str]] = None) -> None:
    """The start of `run_node`, before the node is built: the stop-signal handlers (before
    rclpy chains its own to them), SIGUSR1 stack dumps, the launcher's death signal, and
    `rclpy.init(args)` (the DDS participant, which the other processes then discover).
    A warm spare (pp_bringup.standby) calls it ahead of its node; `run_node` then skips
    it. A stop signal meanwhile raises KeyboardInterrupt, as it does in a running node."""
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, _on_interrupt)
    # `kill -USR1 PID`: every thread's Python stack into the node's output (a hung node)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    die_with_launcher()
    rclpy.init(args=args)
    _prepared.set()


def run_node(make_node: Callable[[], Node], args: Optional[Sequence[str]] = None) -> None:
    """Init rclpy, spin the node `make_node()` builds until Ctrl-C or shutdown, clean up.

    SIGTERM (what a launcher or `kill` sends) and SIGHUP end the node as SIGINT does: the
    node is destroyed, rclpy shut down, and the process exits 0. The node is built through
    the start-up check (`build_node`): a bad parameter value or a bad or missing file is
    one FATAL line naming it, and exit 2. Started by a pp
    launcher (`PP_LAUNCHER_PID` set), the node gets SIGTERM when the launcher dies.
    SIGUSR1 prints every thread's Python stack to the node's output (a hung node).
    Signals that arrive while the node is being destroyed are recorded, not raised, so
    that its clean-up (a bag closed) runs to its end; a node still alive
    `STOP_WATCHDOG_S` after its first stop signal dumps its stacks and exits (a hung
    clean-up, with no launcher left to escalate, must not leave an orphan).

    SIGINT can land inside a message take, where pybind11 turns the KeyboardInterrupt
    into a RuntimeError ("Unable to convert call argument"); rclpy may not yet count as
    shut down then. A Python-level SIGINT/SIGTERM handler, installed before rclpy chains
    its own to it, records the interrupt, so that such a RuntimeError ends the node cleanly; any
    other RuntimeError is raised.
    """
    if not _prepared.is_set():
        prepare(args)
    node = None
    bad = False
    try:
        node = build_node(make_node)
        rclpy.spin(node)
    except BadConfiguration:
        bad = True             # the node has logged the one line saying why
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if rclpy.ok() and not _interrupted.is_set():
            raise
    finally:
        # a second SIGINT/SIGTERM (a launcher's escalation, a parent's death signal after
        # its SIGINT) must not interrupt the clean-up (a bag being closed); SIGKILL remains
        _cleaning.set()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if bad:
        sys.exit(EXIT_BAD_CONFIGURATION)
