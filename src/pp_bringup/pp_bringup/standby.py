"""`python -m pp_bringup.standby MODULE [ARGS...]`: a warm spare of a node process.

A node with `standby: true` in its graph (docs/LAUNCH.md) has a spare process beside it:
the spare imports the node's module (numpy, OpenCV, rclpy and the node's own code: most
of a Python node's start-up) and then waits, outside the ROS graph, for one line on its
standard input. When the node crashes the launcher writes `go`, and the spare becomes the
node: it runs `MODULE.main()` with `ARGS` as its command line, the arguments a cold start
would have had (`python -m MODULE ARGS`). End of input (the launcher stopping, or gone)
ends the spare with exit code 0 and nothing printed, as do SIGINT, SIGTERM and SIGHUP
while it waits; started by a pp launcher (`PP_LAUNCHER_PID`), it gets SIGTERM from the
kernel should the launcher die, as a node does (`pp_common.ros_node`).

Once warm the spare prints one line, `standby: MODULE imported in S s; waiting`, which the
launcher keeps in the node's log.
"""

import importlib
import os
import signal
import sys
import time

#: the line on standard input that makes the spare the node
GO = b'go'
#: the line the spare prints once its imports are done
READY = 'standby: {module} imported in {seconds:.2f} s; waiting'


def _quit(signum, frame):
    os._exit(0)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        print('usage: python -m pp_bringup.standby MODULE [ARGS...]', file=sys.stderr)
        return 2
    module_name, node_args = argv[0], argv[1:]
    waiting = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    for s in waiting:
        signal.signal(s, _quit)
    from pp_common.ros_node import die_with_launcher
    die_with_launcher()
    t0 = time.monotonic()
    module = importlib.import_module(module_name)
    entry = getattr(module, 'main', None)
    if not callable(entry):
        print(f'standby: module {module_name} has no main()', file=sys.stderr, flush=True)
        return 2
    print(READY.format(module=module_name, seconds=time.monotonic() - t0), flush=True)
    line = sys.stdin.buffer.readline()
    if line.strip() != GO:
        return 0
    # the node's own handlers from here on (pp_common.ros_node.run_node installs them)
    for s in waiting:
        signal.signal(s, signal.SIG_DFL if s != signal.SIGINT else signal.default_int_handler)
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.close(devnull)
    sys.argv = [getattr(module, '__file__', None) or module_name] + node_args
    result = entry()
    return result if isinstance(result, int) else 0


if __name__ == '__main__':
    sys.exit(main())
