"""`pp demo`: the closed loop on the simulated world, one line per ball and the tables
(a `pp.commands` entry point; the run itself is :mod:`pp_bringup.demo`)."""

import os

from pp_common.cli_errors import check_positive


def cmd_demo(args):
    from pp_common.jsonio import check_writable
    from pp_bringup.demo import run_demo
    # the options are checked here, the graph and its parameters by run_demo, before any
    # node starts (ValueError: one line, exit 2)
    if args.balls < 1:
        raise ValueError(f'--balls {args.balls}: serve at least one ball')
    if args.timeout is not None:
        check_positive(args.timeout, '--timeout', ' s')
    for option, path in (('--json', args.json), ('--plot', args.plot)):
        if path:
            check_writable(path, option)
    if args.log_dir and os.path.exists(args.log_dir) and not os.path.isdir(args.log_dir):
        raise ValueError(f'--log-dir {args.log_dir}: not a directory')
    result = run_demo(args)
    if args.json:
        from pp_common.jsonio import write_json
        write_json(args.json, result)            # nan as null: strict JSON
    return 0 if result['ok'] else 1


def add_demo_parser(sub):
    """Add `demo` to the `pp` command line's subparsers."""
    demo = sub.add_parser('demo', help='run the simulated graph and report each ball')
    demo.add_argument('--graph', default='graphs/demo.yaml',
                      help='graph file (relative to config/)')
    demo.add_argument('--balls', type=int, default=30, help='balls to serve (default 30)')
    demo.add_argument('--timeout', type=float, default=None,
                      help='give up after [s] (default 90 + 15 per ball)')
    demo.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                      help='override a node parameter (repeatable)')
    demo.add_argument('--record', metavar='DIR', help='record the session as a rosbag2 '
                      '(MCAP) bag in DIR (a new directory)')
    demo.add_argument('--plot', metavar='PNG', help='write top and side views of the balls')
    demo.add_argument('--images', action='store_true',
                      help='cameras publish images; pp_vision detector nodes detect '
                      '(config/graphs/demo_images.yaml)')
    demo.add_argument('--json', metavar='PATH', help='write the results as JSON')
    demo.add_argument('--log-dir', default=None, help='node logs (default: a temp dir)')
    demo.set_defaults(handler=cmd_demo)
    return demo
