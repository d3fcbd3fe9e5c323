"""``companion router``: a Zenoh router for a fleet (vehicles, sensors and ground stations
connect to it as clients; routers connect to each other to mesh), until Ctrl-C or SIGTERM."""

from __future__ import annotations

import argparse
import signal
import threading
from typing import Any

from pydantic import ValidationError

from companion.cli import COMMANDS
from companion.errors import InputError

DEFAULT_LISTEN = "tcp/127.0.0.1:7447"


def add_parsers(commands: Any) -> None:
    router = commands.add_parser(
        "router",
        help=COMMANDS["router"].help,
        description=__doc__,
    )
    router.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help=f"where it listens (repeatable; default {DEFAULT_LISTEN})",
    )
    router.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="another router to mesh with (repeatable)",
    )
    router.set_defaults(run=run_router)


def run_router(args: argparse.Namespace) -> int:
    from companion.shell.zenoh_session import ZenohConfig, open_session

    try:
        config = ZenohConfig(
            mode="router", listen=args.listen or [DEFAULT_LISTEN], connect=args.connect
        )
    except ValidationError as exc:
        raise InputError(f"router: {exc.errors()[0]['msg']}") from None
    stop = threading.Event()
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda *_: stop.set())
    session: Any = open_session(config)  # zenoh.Session: its close() is untyped
    try:
        print(f"router listening on {', '.join(config.listen)}; Ctrl-C stops it", flush=True)
        stop.wait()
    finally:
        session.close()
    return 0
