"""The autopilot's API link on a serial line: a pseudo-terminal standing in for a UART.

A companion computer most often reaches the flight controller over a serial port (a Raspberry
Pi's UART to the autopilot's TELEM2). The simulator plays that with a pseudo-terminal: it keeps
the master side, and the slave (``/dev/pts/N``) is the "UART", linked from a stable path and
given a UART's ownership where it can (``root:dialout``, mode 0660, as udev makes
``/dev/ttyAMA0``), so that the companion opens it as ``serial://PATH:BAUD`` with the permissions
a real installation has. A byte stream, unlike UDP: packets are reassembled across reads.
"""

from __future__ import annotations

import asyncio
import contextlib
import grp
import os
import tty
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.errors import SimulationError

SERIAL_BAUD = 921600
"""What a companion's UART to TELEM2 usually runs at (a pseudo-terminal ignores it)."""
UART_GROUP = "dialout"
"""The group that owns serial ports on Debian and Raspberry Pi OS."""


class PtyLink:
    """A pseudo-terminal whose slave is linked at ``path``; ``on_packet`` gets each MAVLink
    packet read from the master, ``write`` sends one (dropped while nobody reads: a full line)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # bytes as they are: no echo, no line discipline
        os.set_blocking(self.master, False)
        self.device = Path(os.ttyname(self._slave))
        with contextlib.suppress(KeyError, PermissionError):
            os.chown(self.device, -1, grp.getgrnam(UART_GROUP).gr_gid)
        with contextlib.suppress(PermissionError):
            os.chmod(self.device, 0o660)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.unlink(missing_ok=True)
            path.symlink_to(self.device)
        except OSError as exc:
            self.close()
            raise SimulationError(
                f"cannot link the serial port at {path}: {exc.strerror}"
            ) from None
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.on_packet: Any = None
        self.muted = False

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        loop.add_reader(self.master, self._readable)

    def _readable(self) -> None:
        try:
            data = os.read(self.master, 4096)
        except (BlockingIOError, OSError):  # EIO: the slave side is closed for now
            return
        if self.muted or self.on_packet is None:
            return
        for message in self._parser.parse_buffer(data) or []:
            if not isinstance(message, mavlink.MAVLink_bad_data):
                self.on_packet(bytes(message.get_msgbuf()))

    def write(self, packet: bytes) -> None:
        if self.muted:
            return
        with contextlib.suppress(BlockingIOError, OSError):
            os.write(self.master, packet)

    def close(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        if loop is not None:
            loop.remove_reader(self.master)
        with contextlib.suppress(OSError):
            if self.path.is_symlink() and self.path.resolve() == self.device:
                self.path.unlink()
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
