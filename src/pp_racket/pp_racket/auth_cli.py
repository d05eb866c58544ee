"""`pp auth ...`: the key files of authenticated strike goals (a `pp.commands` entry point).

    pp auth keygen --out FILE [--force]    a new random key, written mode 0600
    pp auth id FILE                        check a key file and print its key id

The planner signs with the key its `auth.key_file` names, the guard node verifies with the
keys its `key_files` name (pp_racket.goal_auth; docs/NETWORK.md, "Who may command the
robot"). A bad path or key file is one line on stderr and exit code 2.
"""

import sys

from pp_racket.goal_auth import key_id_of, load_key, write_key_file


def add_auth_parser(subparsers):
    """Add `auth` and its subcommands to the `pp` parser's subparsers."""
    auth = subparsers.add_parser('auth', help='key files of authenticated strike goals: '
                                              'keygen, id')
    auth.set_defaults(handler=cmd_auth)
    sub = auth.add_subparsers(dest='auth_command', metavar='AUTH_COMMAND', required=True)
    p = sub.add_parser('keygen', help='write a new random key file (mode 0600)')
    p.add_argument('--out', required=True, metavar='FILE', help='key file to write')
    p.add_argument('--force', action='store_true', help='overwrite an existing file')
    p = sub.add_parser('id', help='check a key file and print its key id')
    p.add_argument('file', help='key file')
    return auth


def _keygen(args) -> int:
    key = write_key_file(args.out, overwrite=args.force)
    print(f'wrote {args.out} (mode 0600, key_id {key_id_of(key)}): give it to the planner '
          '(auth.key_file) and the guard (key_files); keep it out of the repository and '
          'the graph files')
    return 0


def _id(args) -> int:
    print(key_id_of(load_key(args.file)))
    return 0


COMMANDS = {'keygen': _keygen, 'id': _id}


def cmd_auth(args) -> int:
    """Run one `pp auth` subcommand; 2 for a bad path or key file (one line on stderr)."""
    try:
        return COMMANDS[args.auth_command](args)
    except FileExistsError:
        print(f'pp auth {args.auth_command}: {args.out} exists (--force overwrites it)',
              file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'pp auth {args.auth_command}: {getattr(args, "out", "")}: '
              f'{exc.strerror or exc}', file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f'pp auth {args.auth_command}: {exc}', file=sys.stderr)
        return 2


def main(argv=None) -> int:
    """`python -m pp_racket.auth_cli ...` (the same as `pp auth ...`)."""
    import argparse
    from pp_common.cli_errors import one_line_parsers
    parser = argparse.ArgumentParser(prog='pp')
    add_auth_parser(parser.add_subparsers(dest='command', required=True))
    one_line_parsers(parser)
    argv = list(sys.argv[1:] if argv is None else argv)
    return cmd_auth(parser.parse_args(['auth'] + argv))


if __name__ == '__main__':
    sys.exit(main())
