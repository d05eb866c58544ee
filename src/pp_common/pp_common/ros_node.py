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
import rclpy.executors
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from pp_common.exit_timer import ExitTimer
from pp_common.ros_diagnostics import declare_period, NodeDiagnostics
from pp_common.ros_params import descriptor

#: set once SIGINT or SIGTERM arrived: a take it interrupts is no error then
_interrupted = threading.Event()

#: the node parameter `executor`: how `run_node` spins the node
EXECUTOR_PARAMETER = 'executor'
#: single: rclpy's SingleThreadedExecutor (a wait set rebuilt for every callback); events:
#: rclpy.experimental.EventsExecutor (a C++ event queue: far less CPU per callback), whose
#: timers run on the system or steady clock only, never on a simulated /clock
#: (rclcpp#2457: its TimersManager has no ROS-time support), so it is refused with
#: use_sim_time true: a node's timers would then never fire; and a subscription callback
#: that takes the message info raises SystemError("null argument to internal routine")
#: in its spin (rclpy 7.1, this build: measured), so a node needing the info must not use it
EXECUTORS = ('single', 'events')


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
    so that an error outside a node's own block ends the same way). The node's `executor`
    parameter is declared and checked first (:func:`declare_executor`)."""
    try:
        declare_executor(node)
        declare_period(node)
        yield
    except BadConfiguration:
        raise
    except START_UP_ERRORS as exc:
        raise _fatal(node.get_logger(), exc) from exc


def declare_executor(node: Node) -> str:
    """The node's `executor` parameter (declared here, read-only, unless declared
    already): `single` or `events`. ValueError names a bad value, and `events` with
    use_sim_time true (see EXECUTORS). A node that needs to know before it subscribes
    (an EventsExecutor passes no message info) calls it in its start-up."""
    if not node.has_parameter(EXECUTOR_PARAMETER):
        node.declare_parameter(EXECUTOR_PARAMETER, EXECUTORS[0], descriptor(
            'how the node is spun: single (rclpy SingleThreadedExecutor) or events '
            '(rclpy.experimental.EventsExecutor: less CPU per callback; its timers run on '
            'the system clock only, so use_sim_time must be false, and it passes no '
            'message info to a callback)', read_only=True))
    kind = node.get_parameter(EXECUTOR_PARAMETER).value
    if kind not in EXECUTORS:
        raise ValueError(f'parameter {EXECUTOR_PARAMETER}: {kind!r} is not one of '
                         f'{", ".join(EXECUTORS)}')
    if kind == 'events' and node.get_parameter('use_sim_time').value:
        raise ValueError(f'parameter {EXECUTOR_PARAMETER}: events runs no timer on the '
                         'simulated clock (use_sim_time is true; rclcpp#2457): use single')
    return kind


def make_executor(node: Node):
    """The executor the node's `executor` parameter names (:func:`declare_executor`),
    the node added."""
    if declare_executor(node) == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    else:
        executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    return executor


#: [s] the longest wait of one EventsExecutor.spin_once (a stop is noticed within it)
EVENTS_WAIT = 0.5


def spin(executor, node: Node) -> None:
    """Spin ``executor`` until the node's context shuts down. An EventsExecutor is spun
    by ``spin_once`` in a loop: its own ``spin()`` (rclpy 7.1, this build) busy-waits at a
    full core and never runs a timer, while ``spin_once`` waits for events without CPU
    and runs timers (measured; tested)."""
    if isinstance(executor, rclpy.executors.Executor):
        executor.spin()
        return
    context = node.context
    while context.ok():
        executor.spin_once(timeout_sec=EVENTS_WAIT)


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


#: [s] the longest a node's teardown may take once inside rclpy's own `Node.destroy_node`
#: (after the node's own clean-up: every pp node's override cleans up, then calls it) and
#: `rclpy.try_shutdown`: the rmw node and context destroyed. Measured: milliseconds; one
#: that hangs (rmw_destroy_node, seen in loaded CI runs: a node stuck there more than 13 s,
#: holding the GIL) never ends, so the process then exits 0 (pp_common.exit_timer)
MIDDLEWARE_TEARDOWN_S = 5.0


class MiddlewareTeardownBound:
    """Arms an ExitTimer(0) of `limit` seconds when the calling thread enters rclpy's
    `Node.destroy_node` (a profile hook, this thread only), or at `enter()`, whichever is
    first; `done()` disarms it. A clean-up of the node's own, however long, runs before
    that entry and is never cut short."""

    def __init__(self, limit: Optional[float] = None):
        self.limit = MIDDLEWARE_TEARDOWN_S if limit is None else limit
        self.timer = ExitTimer(0)

    def _profile(self, frame, event, arg):
        if event == 'call' and frame.f_code is Node.destroy_node.__code__:
            self.enter()

    def watch(self) -> None:
        sys.setprofile(self._profile)

    def enter(self) -> None:
        sys.setprofile(None)
        self.timer.arm(self.limit)

    def done(self) -> None:
        sys.setprofile(None)
        self.timer.cancel()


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
    Each node publishes its 1 Hz diagnostics (`pp_common.ros_diagnostics`).
    Signals that arrive while the node is being destroyed are recorded, not raised, so
    that its clean-up (a bag closed) runs to its end; a node still alive
    `STOP_WATCHDOG_S` after its first stop signal dumps its stacks and exits (a hung
    clean-up, with no launcher left to escalate, must not leave an orphan). A teardown
    stuck inside rclpy itself (the rmw node's destruction, after the node's own clean-up)
    for `MIDDLEWARE_TEARDOWN_S` ends the process with exit 0 and a WARN line
    (:class:`MiddlewareTeardownBound`).

    SIGINT can land inside a message take, where pybind11 turns the KeyboardInterrupt
    into a RuntimeError ("Unable to convert call argument"); rclpy may not yet count as
    shut down then. A Python-level SIGINT/SIGTERM handler, installed before rclpy chains
    its own to it, records the interrupt, so that such a RuntimeError ends the node cleanly; any
    other RuntimeError is raised.
    """
    if not _prepared.is_set():
        prepare(args)
    node = executor = None
    bad = False
    try:
        node = build_node(make_node)
        with start_up_checks(node):
            executor = make_executor(node)
            NodeDiagnostics(node)
        spin(executor, node)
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
        bound = MiddlewareTeardownBound()
        bound.watch()
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        bound.enter()
        rclpy.try_shutdown()
        bound.done()
        if _interrupted.is_set():       # the stop watchdog again (the bound replaced it)
            faulthandler.dump_traceback_later(STOP_WATCHDOG_S, exit=True)
    if bad:
        sys.exit(EXIT_BAD_CONFIGURATION)
