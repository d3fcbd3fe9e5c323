"""Installing the daemon as a systemd service: the unit, its grants, the config, the command.

What ``companion service install`` writes, all under ``root`` (``/`` on a real machine):
- ``/etc/systemd/system/companion.service``: the shipped unit (``systemd/companion.service``)
  with ``ExecStart`` pointing at the ``companion`` of the virtual environment it runs from;
- a drop-in ``companion.service.d/serial.conf`` when the config's autopilot URL is a serial port:
  that one device allowed (``DeviceAllow=``, a path under ``/dev``) and its group added, nothing
  else (the unit keeps ``DevicePolicy=closed``; ``PrivateDevices``' own ``/dev`` would not have
  the port, so that one is lifted);
- a drop-in ``credentials.conf`` with a ``LoadCredential=`` per secret file the config names (TLS
  keys, passwords), which the service then reads from its credentials, not from the root-only file;
- ``/etc/companion/companion.toml`` at the documented defaults if there is none (an existing one is
  checked, never overwritten);
- ``/usr/local/bin/companion``, a link to the command, so that ``sudo companion`` works.
A script could do the same, but not read the config to know which device and which secrets to
grant: that needs the config's own parser, so it is a sub-command.
"""

from __future__ import annotations

import grp
import os
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from companion.shell.config import MAVLINK_URL, SECRET_KEYS, CompanionConfig, documented_defaults

UNIT = "companion.service"
DEFAULT_EXEC = "/opt/companion/venv/bin/companion"
DEFAULT_CONFIG = Path("/etc/companion/companion.toml")
UART_GROUP = "dialout"
DROP_INS = ("serial.conf", "credentials.conf")
"""The grants install may write in the unit's drop-in folder."""


@dataclass(frozen=True)
class Layout:
    """Where things go, under ``root``."""

    root: Path = Path("/")

    def under(self, path: Path | str) -> Path:
        return self.root / Path(path).relative_to("/")

    @property
    def unit(self) -> Path:
        return self.under(f"/etc/systemd/system/{UNIT}")

    @property
    def drop_ins(self) -> Path:
        return self.under(f"/etc/systemd/system/{UNIT}.d")

    @property
    def command_link(self) -> Path:
        return self.under("/usr/local/bin/companion")


def shipped_unit() -> str:
    return resources.files("companion").joinpath("data", UNIT).read_text()


def unit_for(command: Path, config: Path, template: str | None = None) -> str:
    """The shipped unit running ``command`` with ``config``."""
    text = template if template is not None else shipped_unit()
    return text.replace(
        f"ExecStart={DEFAULT_EXEC} run --config {DEFAULT_CONFIG}",
        f"ExecStart={command} run --config {config}",
    )


def serial_grant(url: str, layout: Layout = Layout()) -> str | None:
    """The drop-in that lets the service open the serial port of ``url`` (None: not serial)."""
    m = MAVLINK_URL.match(url)
    if m is None or m["device"] is None:
        return None
    device = m["device"]
    try:
        group = grp.getgrgid(os.stat(layout.under(device)).st_gid).gr_name
    except (OSError, KeyError):
        group = UART_GROUP  # not plugged in yet: the group serial ports have on Debian
    return (
        "# Written by `companion service install`: the autopilot's serial port, and no other.\n"
        "[Service]\n"
        "PrivateDevices=no\n"
        f"DeviceAllow={device} rw\n"
        f"SupplementaryGroups={group}\n"
    )


def credentials_grant(config: CompanionConfig) -> str | None:
    """The drop-in handing the config's secret files to the service as credentials."""
    files = [getattr(config.zenoh, key) for key in SECRET_KEYS]
    lines = [f"LoadCredential={p.name}:{p.resolve()}" for p in files if p is not None]
    if not lines:
        return None
    header = "# Written by `companion service install`: secrets as systemd credentials.\n"
    return header + "[Service]\n" + "".join(f"{line}\n" for line in lines)


def install(
    layout: Layout, command: Path, config_path: Path, config: CompanionConfig | None
) -> list[str]:
    """Write the unit, its drop-ins, the config if missing and the command's link; returns what
    was done, one line each. ``config`` is the existing config, already checked (None: none)."""
    done: list[str] = []
    target = layout.under(config_path)
    if config is None:
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(documented_defaults())
        target.chmod(0o644)
        done.append(f"wrote {config_path} at the documented defaults: edit it")
        config = CompanionConfig()
    else:
        done.append(f"kept {config_path} (checked)")
    layout.unit.parent.mkdir(parents=True, exist_ok=True)
    layout.unit.write_text(unit_for(command, config_path))
    done.append(f"wrote {layout.unit} (ExecStart={command})")
    grants = (serial_grant(config.mavlink.url, layout), credentials_grant(config))
    for name, text in zip(DROP_INS, grants, strict=True):
        path = layout.drop_ins / name
        if text is None:
            path.unlink(missing_ok=True)
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        granted = ", ".join(re.findall(r"^(?:DeviceAllow|LoadCredential)=(\S+)", text, re.M))
        done.append(f"wrote {path} ({granted})")
    link = layout.command_link
    link.parent.mkdir(parents=True, exist_ok=True)
    link.unlink(missing_ok=True)
    link.symlink_to(command)
    done.append(f"linked {link} -> {command}")
    return done


def uninstall(layout: Layout) -> list[str]:
    """Remove what :func:`install` wrote, except the config and the flight logs."""
    done = []
    for path in (layout.drop_ins / name for name in DROP_INS):
        if path.exists():
            path.unlink()
            done.append(f"removed {path}")
    if layout.drop_ins.is_dir() and not any(layout.drop_ins.iterdir()):
        layout.drop_ins.rmdir()
    for path in (layout.unit, layout.command_link):
        if path.is_symlink() or path.exists():
            path.unlink()
            done.append(f"removed {path}")
    return done
