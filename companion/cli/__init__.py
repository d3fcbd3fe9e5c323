"""The ``companion`` command: one sub-command per job; input errors are one line and exit 2.

Only :class:`companion.errors.InputError` (bad input a person can fix) becomes exit status 2;
any other exception is a bug or a fault and keeps its traceback. Ctrl-C is one line and exit
130 (a command that shuts down on it says what it shut down itself).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from companion.errors import InputError

COMMANDS = {
    "plan": "plan",
    "bench": "bench",
    "run": "run",
    "check-config": "run",
    "sim": "sim",
    "suite": "sim",
    "plot": "sim",
    "certs": "certs",
    "service": "service",
    "router": "router",
}
"""The module (``companion/cli/<module>.py``) each sub-command is in. Only the one asked for is
imported: every module's imports, the study's, the daemon's, the certificates', took a
second or two before any command started, and held up the suite's workers (``--help`` or an
unknown command imports them all)."""


class UsageError(InputError):
    """Bad input from the user: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message} (see --help)")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser with ``command``'s sub-commands only, or with all of them (None, or a name
    that is none of :data:`COMMANDS`)."""
    parser = _Parser(prog="companion", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    modules = [COMMANDS[command]] if command in COMMANDS else dict.fromkeys(COMMANDS.values())
    for module in modules:
        importlib.import_module(f"companion.cli.{module}").add_parsers(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser(argv[0] if argv else None).parse_args(argv)
        result: int = args.run(args)
        return result
    except InputError as exc:
        print(f"companion: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # starting, or a command that leaves it to us
        print("companion: interrupted", file=sys.stderr)
        return 130
