"""Errors of the `pp` command line as one line on stderr, no traceback, no usage block.

A user's mistake (a bad option, a missing or malformed file) ends a command with exit
status 2, a failure of the work itself with 1 (docs: README, `pp --help`). Here: the
argparse errors of every parser in one line (:func:`one_line_errors`,
:func:`one_line_parsers`), a message that spans lines (a YAML parser's, with its marks)
folded into one naming the file, the line and the column (:func:`one_line`), and the
checks of numeric options before any long work starts (:func:`check_positive`); output
paths are checked with :func:`pp_common.jsonio.check_writable`.
"""

import argparse
import sys
from typing import Optional


def one_line_errors(parser, prefix: Optional[str] = None):
    """``parser`` (argparse) with its usage errors printed as ``PREFIX: error: MESSAGE``
    (``PREFIX``: ``prefix``, or the parser's ``prog``) and exit status 2."""
    def error(message):
        print(f'{prefix or parser.prog}: error: {one_line(message)}', file=sys.stderr)
        sys.exit(2)
    parser.error = error
    return parser


def one_line_parsers(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """:func:`one_line_errors` on ``parser`` and every subcommand parser below it (but one
    given its own already)."""
    if 'error' not in vars(parser):
        one_line_errors(parser)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in set(action.choices.values()):
                one_line_parsers(sub)
    return parser


def _yaml_mark(exc: BaseException):
    """The YAML error (with a ``problem_mark``) in ``exc``'s chain of causes, or None."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if getattr(exc, 'problem_mark', None) is not None:
            return exc
        exc = exc.__cause__ or exc.__context__
    return None


def one_line(error) -> str:
    """The message of ``error`` (an exception or a text) as one line.

    A YAML syntax error keeps its file's text before it and becomes ``line L, column C:
    PROBLEM (CONTEXT)``; any other message of several lines is joined with ``'; '``.
    """
    text = str(error)
    if isinstance(error, BaseException):
        yexc = _yaml_mark(error)
        if yexc is not None:
            mark = yexc.problem_mark
            head = text.split(str(yexc))[0] if str(yexc) in text else ''
            what = yexc.problem or 'syntax error'
            if getattr(yexc, 'context', None):
                what += f' ({yexc.context})'
            return f'{head}line {mark.line + 1}, column {mark.column + 1}: {what}'
        if isinstance(error, KeyError) and error.args:
            text = str(error.args[0])
        cause = error.__cause__
        if isinstance(cause, OSError) and cause.strerror and str(cause) in text:
            text = text.replace(str(cause), cause.strerror)     # the path is named already
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return '; '.join(lines)


def check_positive(value, option: str, unit: str = '') -> None:
    """ValueError naming ``option`` unless ``value`` is a number > 0 (and not NaN)."""
    if not (value is not None and value > 0):
        raise ValueError(f'{option} must be > 0{unit}, got {value}')
