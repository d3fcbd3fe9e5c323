"""The ``companion`` command: one sub-command per job; input errors are one line and exit 2.

Only :class:`companion.errors.InputError` (bad input a person can fix) becomes exit status 2;
any other exception is a bug or a fault and keeps its traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from companion.cli import bench, certs, plan, router, run, service, sim
from companion.errors import InputError


class UsageError(InputError):
    """Bad input from the user: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message} (see --help)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="companion", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    plan.add_parser(commands)
    bench.add_parser(commands)
    run.add_parsers(commands)
    sim.add_parsers(commands)
    certs.add_parser(commands)
    service.add_parser(commands)
    router.add_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        result: int = args.run(args)
        return result
    except InputError as exc:
        print(f"companion: error: {exc}", file=sys.stderr)
        return 2
