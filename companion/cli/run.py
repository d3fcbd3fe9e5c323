"""``companion run --config FILE`` (the service) and ``companion check-config FILE``."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import signal
import time
from pathlib import Path
from typing import Any

from companion import __version__
from companion.cli import COMMANDS
from companion.core import compiled
from companion.errors import InputError
from companion.shell import logs
from companion.shell.config import CompanionConfig, documented_defaults
from companion.shell.daemon import Daemon, serve
from companion.shell.preflight import load_checked
from companion.shell.service_log import ServiceLog

log = logging.getLogger("companion")


def add_parsers(commands: Any) -> None:
    run = commands.add_parser("run", help=COMMANDS["run"].help)
    run.add_argument("--config", type=Path, required=True, help="e.g. configs/companion.toml")
    run.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING"])
    run.add_argument(
        "--view", action="store_true", help="serve the live view ([view] enabled = true)"
    )
    run.add_argument(
        "--log-format",
        default="auto",
        choices=["auto", "json", "text"],
        help="auto: JSON lines under systemd's journal, text on a terminal",
    )
    run.set_defaults(run=run_daemon)
    check = commands.add_parser("check-config", help=COMMANDS["check-config"].help)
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


def startup_line(config: CompanionConfig, path: Path) -> str:
    """What a person checks first: which build flies which vehicle, where, from which file."""
    z = config.zenoh
    return (
        f"companion {__version__} starting: vehicle {config.vehicle.id}, config {path}, "
        f"autopilot {config.mavlink.url} system {config.mavlink.system_id}, "
        f"zenoh {z.mode} listen {z.listen or '-'} connect {z.connect or '-'} "
        f"({z.authenticates or 'no authentication'}), control {config.control.rate_hz:g} Hz"
    )


def run_daemon(args: argparse.Namespace) -> int:
    config = load_checked(args.config, args.view)  # a bad value stops start-up, in one line
    logs.configure(args.log_level, args.log_format)
    log.info("%s", startup_line(config, args.config))
    for stale in compiled.prune(compiled.FOLDER, time.time()):
        log.info("deleted another version's compiled kernels, unused for 30 days: %s", stale)

    flights = (
        ServiceLog(config.log, config.vehicle.id, config.grid.resolution_m)
        if config.log.enabled
        else None
    )
    daemon = Daemon(config, flights.tick, flights.epoch_s) if flights else Daemon(config)
    if flights is not None:
        daemon.show_scenes(flights.scene)

    async def main() -> None:
        task = asyncio.create_task(serve(daemon))
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, task.cancel)
        with contextlib.suppress(asyncio.CancelledError):
            await task

    try:
        asyncio.run(main())
    finally:
        if flights is not None:
            flights.close()
    return 0
