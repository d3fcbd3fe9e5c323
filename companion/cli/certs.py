"""``companion certs FOLDER [NAME ...]``: a bench CA and one certificate per identity (mTLS)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from companion.cli import COMMANDS
from companion.shell.certificates import make_authority

DEFAULT_NAMES = ["companion", "gcs", "lidar"]


def add_parsers(commands: Any) -> None:
    certs = commands.add_parser("certs", help=COMMANDS["certs"].help)
    certs.add_argument("folder", type=Path, help="where ca.pem, NAME.pem and NAME.key go")
    certs.add_argument(
        "names",
        nargs="*",
        default=DEFAULT_NAMES,
        help="identities (certificate common names): the daemon, commanders, sensors "
        f"(default: {' '.join(DEFAULT_NAMES)})",
    )
    certs.set_defaults(run=make)


def make(args: argparse.Namespace) -> int:
    folder: Path = args.folder
    ca = make_authority(folder, args.names)
    own = args.names[0]
    print(f"{ca}: a CA, and {', '.join(f'{n}.pem' for n in args.names)} signed by it")
    print("the daemon's [zenoh] table (docs/security.md):")
    print(f'  listen = ["tls/127.0.0.1:7448"]\n  tls_root_ca = "{ca}"')
    print(f'  tls_certificate = "{folder / own}.pem"\n  tls_private_key = "{folder / own}.key"')
    return 0
