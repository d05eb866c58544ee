"""`python -m pp_bringup.standby MODULE [ARGS...]`: a warm spare of a node process.

A node with `standby: true` in its graph (docs/LAUNCH.md) has a spare process beside it:
the spare imports the node's module (numpy, OpenCV, rclpy and the node's own code: most
of a Python node's start-up) and does the start of `pp_common.ros_node.run_node` but for
the node (`prepare`: the signal handlers and `rclpy.init` with the node's command line,
so that its DDS participant is discovered by the other processes while it waits, with no
node, publisher or subscription of its own). Then it waits for one line on its standard
input. When the node crashes the launcher writes `go`, and the spare becomes the node: it
runs `MODULE.main()` with `ARGS` as its command line, the arguments a cold start would
have had (`python -m MODULE ARGS`). End of input (the launcher stopping, or gone) ends
the spare with exit code 0 and nothing printed, as do SIGINT, SIGTERM and SIGHUP while
it waits; started by a pp launcher (`PP_LAUNCHER_PID`), it gets SIGTERM from the kernel
should the launcher die, as a node does.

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
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, _quit)            # quiet until the node's handlers are set
    from pp_common.ros_node import die_with_launcher, prepare
    die_with_launcher()
    t0 = time.monotonic()
    module = importlib.import_module(module_name)
    entry = getattr(module, 'main', None)
    if not callable(entry):
        print(f'standby: module {module_name} has no main()', file=sys.stderr, flush=True)
        return 2
    # the node's own start-up but for the node: its handlers, rclpy.init with its command
    # line (the DDS participant, discovered by the others while the spare waits)
    sys.argv = [getattr(module, '__file__', None) or module_name] + node_args
    prepare()
    print(READY.format(module=module_name, seconds=time.monotonic() - t0), flush=True)
    import rclpy
    try:
        line = sys.stdin.buffer.readline()
    except KeyboardInterrupt:              # a stop signal while it waits
        line = b''
    if line.strip() != GO:
        rclpy.try_shutdown()
        return 0
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.close(devnull)
    result = entry()
    return result if isinstance(result, int) else 0


if __name__ == '__main__':
    sys.exit(main())
