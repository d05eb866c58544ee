"""Usage errors of the `pp` command line as one line on stderr (no usage block), exit 2."""

import sys
from typing import Optional


def one_line_errors(parser, prefix: Optional[str] = None):
    """``parser`` (argparse) with its usage errors printed as ``PREFIX: error: MESSAGE``
    (``PREFIX``: ``prefix``, or the parser's ``prog``) and exit status 2."""
    def error(message):
        print(f'{prefix or parser.prog}: error: {message}', file=sys.stderr)
        sys.exit(2)
    parser.error = error
    return parser
