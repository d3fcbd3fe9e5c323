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
from typing import NamedTuple, NoReturn

from companion.errors import InputError

DESCRIPTION = (
    "Obstacle avoidance for a drone's companion computer: plan on a grid map, compare the "
    "planners, fly the simulator, run the daemon. Bad input (a map, a cell, a config value) is "
    "one line on stderr and exit status 2; Ctrl-C exits 130."
)
"""What ``companion --help`` says the command is (the module's docstring is for its readers)."""
EPILOG = "Each command's own options: companion COMMAND --help."


class Command(NamedTuple):
    module: str
    """``companion/cli/<module>.py``, which builds its parser and runs it."""
    help: str
    """Its line in ``companion --help``."""


COMMANDS = {
    "plan": Command("plan", "plan a path on a grid map"),
    "bench": Command("bench", "compare every planner and measure how time grows with the grid"),
    "run": Command("run", "run the companion daemon (what systemd starts)"),
    "check-config": Command("run", "validate a config file without starting"),
    "sim": Command("sim", "fly a simulated drone through a scenario with the whole stack"),
    "suite": Command("sim", "fly every scenario and judge the lot"),
    "plot": Command("sim", "draw a flight log (from companion sim) as a PNG"),
    "certs": Command(
        "certs", "make a bench CA and a certificate per identity for mutual TLS on Zenoh"
    ),
    "service": Command("service", "install or remove the systemd service"),
    "router": Command("router", "run a Zenoh router that a fleet's vehicles connect to"),
}
"""Each sub-command's module and line. Only the module of the one asked for is imported:
every module's imports, the study's, the daemon's, the certificates', took a second or two
before any command started, and held up the suite's workers; ``--help`` and an unknown
command are answered from this table alone (importing them all took 2.5 s)."""


class UsageError(InputError):
    """Bad input from the user: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message} (see --help)")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser with ``command``'s module's sub-commands, in full; for None, or a name that
    is none of :data:`COMMANDS`, every command by its name and line alone: enough for
    ``--help`` and to say what is not a command."""
    parser = _Parser(prog="companion", description=DESCRIPTION, epilog=EPILOG)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    if command in COMMANDS:
        importlib.import_module(f"companion.cli.{COMMANDS[command].module}").add_parsers(commands)
    else:
        for name, known in COMMANDS.items():
            commands.add_parser(name, help=known.help)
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
