"""``companion run --config FILE`` (the service) and ``companion check-config FILE``."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import signal
import sys
from pathlib import Path
from typing import Any

from companion.errors import InputError
from companion.shell.config import documented_defaults
from companion.shell.daemon import Daemon, serve
from companion.shell.preflight import load_checked


def add_parsers(commands: Any) -> None:
    run = commands.add_parser("run", help="run the companion daemon (what systemd starts)")
    run.add_argument("--config", type=Path, required=True, help="e.g. configs/companion.toml")
    run.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING"])
    run.set_defaults(run=run_daemon)
    check = commands.add_parser("check-config", help="validate a config file without starting")
    check.add_argument("config", type=Path, nargs="?")
    check.add_argument(
        "--defaults", action="store_true", help="print every key at its default, documented"
    )
    check.set_defaults(run=check_config)


def check_config(args: argparse.Namespace) -> int:
    if args.defaults:
        print(documented_defaults(), end="")
        return 0
    if args.config is None:
        raise InputError("check-config needs a FILE (or --defaults)")
    config = load_checked(args.config)
    access = config.zenoh.authenticates
    who = (
        f"access control by {access}: commanders {', '.join(config.command.commanders)}, "
        f"sensors {', '.join(config.ingest.sources)}"
        if access
        else "no authentication: anyone who reaches the endpoint may command"
    )
    print(
        f"{args.config}: ok (vehicle {config.vehicle.id}, autopilot {config.mavlink.url} "
        f"system {config.mavlink.system_id}, zenoh {config.zenoh.mode}; {who})"
    )
    return 0


def run_daemon(args: argparse.Namespace) -> int:
    config = load_checked(args.config)  # a bad value stops start-up here, with one line
    logging.basicConfig(
        level=args.log_level, stream=sys.stderr, format="%(levelname)s %(name)s: %(message)s"
    )

    async def main() -> None:
        task = asyncio.create_task(serve(Daemon(config)))
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, task.cancel)
        with contextlib.suppress(asyncio.CancelledError):
            await task

    asyncio.run(main())
    return 0
