"""``python -m sim SCENARIO [--instance I] [--connect ENDPOINT] [--serial PATH]``: the simulator.

For MAVSDK, MAVProxy or QGroundControl on loopback; stops cleanly on Ctrl-C. A bad scenario file
is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

from companion.errors import InputError
from companion.shell.zenoh_session import ZenohConfig, loopback
from sim.app import SimOptions, run
from sim.scenario import resolve

ZENOH_BASE_PORT = 7447


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="a scenario .toml file or a shipped name (u-trap, ...)")
    parser.add_argument(
        "--instance",
        type=int,
        default=0,
        choices=range(0, 40),
        metavar="I",
        help="vehicle instance: UDP 14580+I -> 14540+I, sysid 1+I (default 0)",
    )
    parser.add_argument(
        "--connect",
        metavar="ZENOH_ENDPOINT",
        help="connect to this Zenoh endpoint (default: listen on "
        f"tcp/127.0.0.1:{ZENOH_BASE_PORT}+I)",
    )
    parser.add_argument(
        "--serial",
        type=Path,
        metavar="PATH",
        help="the companion's link on a pseudo-terminal linked at PATH, as a UART, "
        "instead of UDP (MAVSDK: serial://PATH:921600)",
    )
    args = parser.parse_args(argv)
    try:
        if args.connect:
            zenoh = ZenohConfig(connect=[args.connect])
        else:
            zenoh = ZenohConfig(listen=[loopback(ZENOH_BASE_PORT + args.instance)])
        asyncio.run(
            run(resolve(args.scenario), SimOptions(args.instance, zenoh, serial=args.serial))
        )
    except InputError as exc:
        print(f"python -m sim: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
