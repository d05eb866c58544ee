"""`pp bag ...`: the bag tools on the command line.

    pp bag info BAG [--json PATH]
    pp bag export BAG --out CSV [--states TOPIC] [--json PATH]
    pp bag compare A B [--json PATH]
    pp bag play BAG [--rate R] [--loop] [--topics T ...] [--start S] [--clock [HZ]]
                    [--exclude T ...] [--include-commands] [--dry-run]
    pp bag reindex BAG

`play` runs the player node (pp_bag.player_node) in the user's ROS domain, like
`ros2 bag play`, without the command topics (strike goals, racket pose and twist:
pp_bag.replay.COMMAND_TOPICS) unless `--include-commands`; `--dry-run` prints what it
would publish and starts no node. Tables are printed as markdown; `--json` writes the
figures. A path that is no bag, or a topic the bag lacks, is one line on stderr and exit
code 2; a failure while working, exit code 1.
"""

import subprocess
import sys

from pp_common.jsonio import write_json


def add_bag_parser(subparsers):
    """Add `bag` and its subcommands to the `pp` parser's subparsers."""
    bag = subparsers.add_parser('bag', help='rosbag2 tools: info, export, compare, play, '
                                            'reindex')
    bag.set_defaults(handler=cmd_bag)
    sub = bag.add_subparsers(dest='bag_command', metavar='BAG_COMMAND', required=True)
    p = sub.add_parser('info', help='topics, types, counts, duration and rates of a bag')
    p.add_argument('bag', help='bag directory')
    p.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    p = sub.add_parser('export', help='ball states to a trajectory CSV (for pp eval-predict) '
                                      'and the predictions beside it')
    p.add_argument('bag', help='bag directory')
    p.add_argument('--out', required=True, metavar='CSV', help='trajectory CSV to write')
    p.add_argument('--states', default='ball/state', metavar='TOPIC',
                   help='BallState topic to export (default ball/state; ball/truth for the '
                        'simulated truth)')
    p.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    p = sub.add_parser('compare', help='per-ball strike-point differences of two runs over '
                                       'the same session')
    p.add_argument('bag_a', help='first bag directory')
    p.add_argument('bag_b', help='second bag directory')
    p.add_argument('--json', metavar='PATH', help='write the figures as JSON')
    p = sub.add_parser('play', help='replay a bag into the live graph with its timing')
    p.add_argument('bag', help='bag directory')
    p.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1.0)')
    p.add_argument('--loop', action='store_true', help='play again and again')
    p.add_argument('--topics', nargs='+', default=[], metavar='T', help='topics to play')
    p.add_argument('--start', type=float, default=0.0, metavar='S',
                   help='skip the first S seconds of the bag')
    p.add_argument('--clock', type=float, nargs='?', const=100.0, default=None, metavar='HZ',
                   help='publish /clock from the bag time (default 100 Hz)')
    p.add_argument('--wait-for', nargs='+', default=[], metavar='T',
                   help='wait until these topics have subscribers before playing')
    p.add_argument('--exclude', action='append', default=[], metavar='T',
                   help='leave this topic out too (repeatable)')
    p.add_argument('--include-commands', action='store_true',
                   help='play the command topics too (strike_goal, racket/pose, '
                        'racket/twist and the guarded/ ones, left out by default: a live '
                        'driver would execute them)')
    p.add_argument('--dry-run', action='store_true',
                   help='print the topics it would publish, with their message counts, '
                        'and the ones left out; publish nothing')
    p = sub.add_parser('reindex', help='write the metadata.yaml of a bag whose recording '
                                       'was killed')
    p.add_argument('bag', help='bag directory')
    return bag


def _write_json(path, data) -> None:
    if path:
        write_json(path, data)


def _info(args) -> int:
    from pp_bag.tools import format_info, info
    res = info(args.bag)
    print(format_info(res))
    _write_json(args.json, res)
    return 0


def _export(args) -> int:
    from pp_bag.tools import export
    res = export(args.bag, args.out, state_topic=args.states)
    print(f'wrote {res["csv"]} ({res["states"]} states of {res["trajectories"]} balls) and '
          f'{res["predictions_csv"]} ({res["predictions"]} predictions)')
    print()
    print('| ball | states |')
    print('|---|---|')
    for tid, n in res['per_ball'].items():
        print(f'| {tid} | {n} |')
    print(f'\nscore it: pp eval-predict {res["csv"]}')
    _write_json(args.json, res)
    return 0


def _compare(args) -> int:
    from pp_bag.tools import compare, format_compare
    res = compare(args.bag_a, args.bag_b)
    print(format_compare(res))
    _write_json(args.json, res)
    return 0


def _play(args) -> int:
    from pp_bag.replay import (BagError, open_bag, PlayConfig, play_events, play_selection,
                               resolve_topic)
    from pp_common.node_args import ros_args

    try:
        config = PlayConfig(rate=args.rate, loop=args.loop, topics=tuple(args.topics),
                            start_offset=args.start, clock_rate=args.clock or 0.0,
                            exclude=tuple(args.exclude),
                            include_commands=args.include_commands)
    except ValueError as exc:
        raise BagError(str(exc)) from exc
    if args.dry_run:
        from pp_bag.tools import format_play_plan, play_plan
        plan = play_plan(args.bag, config)
        for name in args.wait_for:
            if resolve_topic(name, plan['played']) is None:
                raise BagError(f'--wait-for {name}: not a played topic')
        if args.include_commands:
            print('WARN: --include-commands: the command topics are played; a live driver '
                  'would execute them', file=sys.stderr)
        print(format_play_plan(plan))
        return 0
    with open_bag(args.bag) as bag:       # refuse a bad path, topic or offset here
        topics, _ = play_selection(bag, config)
        bag.check_types(topics)
        next(play_events(bag, config, topics), None)
        for name in args.wait_for:
            bag.select([name])
    params = {'bag': str(bag.path), 'rate': float(args.rate), 'loop': args.loop,
              'start_offset': float(args.start)}
    if args.topics:
        params['topics'] = list(args.topics)
    if args.exclude:
        params['exclude_topics'] = list(args.exclude)
    if args.include_commands:
        params['include_commands'] = True
    if args.wait_for:
        params['wait_for'] = list(args.wait_for)
    if args.clock is not None:
        params.update(clock=True, clock_rate=float(args.clock))
    cmd = [sys.executable, '-m', 'pp_bag.player_node'] + ros_args('player', params)
    proc = subprocess.Popen(cmd)
    try:
        return proc.wait()
    except KeyboardInterrupt:     # Ctrl-C reached the player too: let it close
        return proc.wait()


def _reindex(args) -> int:
    from pathlib import Path
    from pp_bag.recover import recover
    if not Path(args.bag).exists():
        raise FileNotFoundError(f'bag {args.bag} does not exist')
    if not Path(args.bag).is_dir():
        raise NotADirectoryError(f'bag {args.bag} is not a directory')
    counts = recover(args.bag)
    print(f'{args.bag}: indexed (metadata.yaml matches the MCAP file)')
    print()
    print('| topic | messages |')
    print('|---|---|')
    for topic, n in sorted(counts.items()):
        print(f'| {topic} | {n} |')
    return 0


COMMANDS = {'info': _info, 'export': _export, 'compare': _compare, 'play': _play,
            'reindex': _reindex}


def check_outputs(args) -> None:
    """ValueError naming an output path (--json, --out) that cannot be written, before the
    bag is read."""
    from pp_common.jsonio import check_writable
    for option in ('json', 'out'):
        path = getattr(args, option, None)
        if path:
            check_writable(path, '--' + option)


def cmd_bag(args) -> int:
    """Run one `pp bag` subcommand; 2 for bad input (one line on stderr), 1 on failure."""
    from pp_bag.replay import BagError
    from pp_common.cli_errors import one_line
    try:
        check_outputs(args)
    except ValueError as exc:
        print(f'pp bag {args.bag_command}: {exc}', file=sys.stderr)
        return 2
    try:
        return COMMANDS[args.bag_command](args)
    except (BagError, FileNotFoundError, NotADirectoryError) as exc:
        print(f'pp bag {args.bag_command}: {one_line(exc)}', file=sys.stderr)
        return 2
    except (ValueError, OSError, RuntimeError) as exc:
        print(f'pp bag {args.bag_command}: {one_line(exc)}', file=sys.stderr)
        return 1


def main(argv=None) -> int:
    """`python -m pp_bag.cli ...` (the same as `pp bag ...`)."""
    import argparse
    parser = argparse.ArgumentParser(prog='pp')
    add_bag_parser(parser.add_subparsers(dest='command', required=True))
    argv = list(sys.argv[1:] if argv is None else argv)
    return cmd_bag(parser.parse_args(['bag'] + argv))


if __name__ == '__main__':
    sys.exit(main())
