"""`pp viz serve`: the live graph to Foxglove (a `pp.commands` entry point of pp_viz).

The server is :mod:`pp_viz.serve_node`, run in this process; it (rclpy, foxglove-sdk) is
imported only when the command runs, so that `pp --help` stays quick.
"""


def cmd_viz_serve(args):
    from pp_viz.serve import check_host, check_port, DEFAULT_HOST, DEFAULT_PORT
    from pp_viz.serve_node import serve
    host = DEFAULT_HOST if args.host is None else args.host
    port = DEFAULT_PORT if args.port is None else args.port
    try:                        # one line, exit 2, before anything starts
        check_host(host, args.allow_remote)
        check_port(port)
    except ValueError as exc:
        raise ValueError(f'--{exc}') from None
    serve(host=host, port=port, allow_remote=args.allow_remote)
    return 0


def add_viz_parser(sub):
    """Add `viz` to the `pp` command line's subparsers."""
    viz = sub.add_parser('viz', help='visualization: serve the live graph to Foxglove')
    what = viz.add_subparsers(dest='viz_command', metavar='WHAT', required=True)
    serve = what.add_parser(
        'serve', help='a Foxglove WebSocket server of the graph (foxglove-sdk, no ROS '
                      'bridge); Ctrl-C ends it')
    serve.add_argument('--host', default=None,
                       help='address to bind (default 127.0.0.1: this machine only)')
    serve.add_argument('--port', type=int, default=None,
                       help='TCP port (default 8765; 0: any free port, logged)')
    serve.add_argument('--allow-remote', action='store_true',
                       help='allow a --host other than a loopback address (the protocol '
                            'has no authentication)')
    serve.set_defaults(handler=cmd_viz_serve)
    return viz
