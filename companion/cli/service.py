"""``companion service install|uninstall``: the systemd unit, as ``companion/shell/install.py``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from companion.cli import COMMANDS
from companion.errors import InputError
from companion.shell.config import load
from companion.shell.install import DEFAULT_CONFIG, Layout, install, uninstall


def add_parsers(commands: Any) -> None:
    service = commands.add_parser("service", help=COMMANDS["service"].help)
    actions = service.add_subparsers(dest="action", required=True)
    put = actions.add_parser(
        "install",
        help="write the unit for this installation's companion, its grants (serial port, "
        "credentials), the config if missing, and /usr/local/bin/companion",
    )
    put.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="the service's config")
    put.set_defaults(run=run_install)
    remove = actions.add_parser(
        "uninstall", help="remove what install wrote (the config and flight logs stay)"
    )
    remove.set_defaults(run=run_uninstall)
    for parser in (put, remove):
        parser.add_argument("--root", type=Path, default=Path("/"), help=argparse.SUPPRESS)


def run_install(args: argparse.Namespace) -> int:
    layout = Layout(args.root)
    if not args.config.is_absolute():
        raise InputError(f"--config {args.config}: the service needs an absolute path")
    existing = layout.under(args.config)
    config = load(existing, environ={}) if existing.exists() else None
    command = Path(sys.executable).with_name("companion")
    try:
        done = install(layout, command, args.config, config)
    except PermissionError as exc:
        raise InputError(f"cannot write {exc.filename}: run it as root (sudo)") from None
    print("\n".join(done))
    print("next: systemctl daemon-reload && systemctl enable --now companion")
    return 0


def run_uninstall(args: argparse.Namespace) -> int:
    try:
        done = uninstall(Layout(args.root))
    except PermissionError as exc:
        raise InputError(f"cannot remove {exc.filename}: run it as root (sudo)") from None
    print("\n".join(done) or "nothing to remove")
    print("then: systemctl daemon-reload")
    return 0
