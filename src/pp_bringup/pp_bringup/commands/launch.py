"""`pp launch GRAPH.yaml [options]`: run a node graph from a graph file until Ctrl-C.

The configuration is refused before anything starts when it is wrong (exit 2, one line
per problem naming the file and the key): an unknown node, a missing file, an unknown
module, a parameter a node does not declare or a value outside its declared type and
range. Then every node runs in its own process, in the environment's ROS_DOMAIN_ID,
until Ctrl-C, SIGTERM or `--duration`; exit 0 when every node stopped cleanly, else 1.
Also `python -m pp_bringup.commands.launch GRAPH ...`. See docs/LAUNCH.md.
"""

import argparse
import sys
import time
from pathlib import Path

from pp_common.cli_errors import one_line, one_line_errors
from pp_bringup.launch import GraphOptions, load_graph, parse_overrides


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f'must be > 0, not {text}')
    return value


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of `pp launch`."""
    p.add_argument('graph', help='graph file (a path, or relative to config/: '
                                 'graphs/demo.yaml)')
    p.add_argument('--sim', action=argparse.BooleanOptionalAction, default=None,
                   help='include (--sim) or drop (--no-sim) the simulated world, the nodes '
                        'of group sim (default: as the graph file says)')
    p.add_argument('--predictor', metavar='NAME', help='predictor.predictor')
    p.add_argument('--planner', metavar='NAME', help='planner.planner')
    p.add_argument('--rig', metavar='FILE',
                   help='camera rig: the `rig` parameter of every node that has one, and '
                        'the cameras of for_each_camera nodes')
    p.add_argument('--params-file', action='append', default=[], metavar='FILE',
                   help='a ROS 2 parameter file (keys node_name or /**) applied after the '
                        "graph's (repeatable)")
    p.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                   help='set a node parameter, YAML value (repeatable; applied last)')
    p.add_argument('--record', metavar='DIR',
                   help='add the recorder node, writing a rosbag2 bag to DIR')
    p.add_argument('--log-dir', metavar='DIR',
                   help='node logs (default: ~/.ros/log/pp_launch_DATE_PID)')
    p.add_argument('--duration', type=_positive, metavar='S',
                   help='stop after S seconds (default: run until Ctrl-C or SIGTERM)')
    p.add_argument('--stop-timeout', type=_positive, default=5.0, metavar='S',
                   help='seconds from SIGINT to SIGTERM at shutdown (default 5; SIGKILL '
                        'follows after 3 s more)')
    p.add_argument('--check', action='store_true',
                   help='check the configuration, print the nodes and exit')
    p.add_argument('--no-check', action='store_true',
                   help="skip the parameter check against the node classes' declarations")
    return p


def add_launch_parser(subparsers) -> argparse.ArgumentParser:
    """Add `launch` to the `pp` command line's subparsers."""
    p = add_arguments(subparsers.add_parser(
        'launch', help='run a node graph from a graph file (config/graphs/)',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter))
    p.set_defaults(handler=cmd_launch)
    return p


def _error(text: str) -> int:
    for line in text.splitlines():
        print(f'pp launch: {line}', file=sys.stderr)
    return 2


def cmd_launch(args) -> int:
    """Check the graph, run it; the exit status (0 clean, 1 failure, 2 refused)."""
    from pp_bringup.graph_check import check_specs
    from pp_bringup.launcher import default_log_dir, Launcher

    options = GraphOptions(sim=args.sim, rig=args.rig, predictor=args.predictor,
                           planner=args.planner, params_files=list(args.params_file),
                           record=args.record)
    try:
        specs = load_graph(args.graph, parse_overrides(args.set), options)
    except ValueError as exc:
        return _error(f'{one_line(exc)}; nothing started')
    if args.record and Path(args.record).exists():
        return _error(f'--record {args.record}: exists already (give a new directory); '
                      'nothing started')
    if not specs:
        return _error(f'graph {args.graph}: no node to start')
    if not args.no_check:
        t0 = time.monotonic()
        problems = check_specs(specs, args.graph)
        if problems:
            return _error('\n'.join(problems + [f'{len(problems)} problem(s); '
                                                'nothing started']))
        took = time.monotonic() - t0
    if args.check:
        for s in specs:
            print(f'{s.full_name}: {" ".join(s.command()[1:])}')
        if not args.no_check:
            print(f'pp launch: {len(specs)} nodes checked in {took:.1f} s')
        return 0
    log_dir = Path(args.log_dir) if args.log_dir else default_log_dir()
    try:
        log_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return _error(f'--log-dir {log_dir}: {exc}; nothing started')
    return Launcher(specs, log_dir, stop_timeout=args.stop_timeout).run(args.duration)


def main(argv=None) -> int:
    parser = add_arguments(one_line_errors(argparse.ArgumentParser(
        prog='pp launch', description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter)))
    return cmd_launch(parser.parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
