"""A ground station for tests: pymavlink on its own UDP port, where the stub's GCS link sends.

It binds a free loopback port (the simulator is told to send there instead of 14550, so two test
runs never meet), hears everything on a thread, and sends commands, modes and sticks as
QGroundControl would (system 255, component 190).
"""

from __future__ import annotations

import math
import socket
import threading
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from sim.udp_links import gcs_ports


class GroundStation:
    def __init__(self) -> None:
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.socket.bind(("127.0.0.1", 0))
        self.socket.settimeout(0.1)
        self.port = int(self.socket.getsockname()[1])
        self.autopilot: tuple[str, int] | None = None
        self.target = 1
        self.mav = mavlink.MAVLink(self, srcSystem=255, srcComponent=190)
        self.heard: list[Any] = []
        self.changed = threading.Condition()
        self.stop = threading.Event()
        self.sticks: tuple[int, int, int, int] | None = None
        self.threads = [
            threading.Thread(target=self._listen, daemon=True),
            threading.Thread(target=self._radio, daemon=True),
        ]

    def connect(self, instance: int) -> GroundStation:
        """Send to the stub's GCS link of ``instance`` (18570+i), as the GCS's link would."""
        self.autopilot = ("127.0.0.1", gcs_ports(instance)[0])
        self.target = 1 + instance  # the stub's system id
        return self

    def write(self, data: bytes) -> None:
        if self.autopilot is not None:
            self.socket.sendto(data, self.autopilot)

    def _listen(self) -> None:
        parser = mavlink.MAVLink(None)
        while not self.stop.is_set():
            try:
                data = self.socket.recv(65536)
            except TimeoutError:
                continue
            for message in parser.parse_buffer(data) or []:
                with self.changed:
                    self.heard.append(message)
                    self.changed.notify_all()

    def _radio(self) -> None:
        while not self.stop.wait(0.04):  # 25 Hz, as QGroundControl's virtual joystick
            if self.sticks is not None:
                self.mav.manual_control_send(self.target, *self.sticks, 0)

    def mark(self) -> int:
        """Where the messages heard from now on begin: take it before sending a request, so a
        fast reply is not missed by a wait that starts after it came."""
        with self.changed:
            return len(self.heard)

    def wait(
        self, match: Callable[[Any], bool], timeout: float = 5.0, since: int | None = None
    ) -> Any:
        """The first message heard since ``since`` (default: now) that ``match``es;
        AssertionError on timeout."""
        with self.changed:
            start = len(self.heard) if since is None else since
            found = self.changed.wait_for(
                lambda: next((m for m in self.heard[start:] if match(m)), None), timeout
            )
        assert found is not None, f"nothing matching heard in {timeout} s"
        return found

    def command(self, command: int, *params: float) -> int:
        """COMMAND_LONG to the autopilot; the result of its COMMAND_ACK."""
        padded = [*params, *[math.nan] * (7 - len(params))]
        since = self.mark()
        self.mav.command_long_send(self.target, 1, command, 0, *padded)
        ack = self.wait(
            lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, 5.0, since
        )
        return int(ack.result)

    def __enter__(self) -> GroundStation:
        for thread in self.threads:
            thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        for thread in self.threads:
            thread.join(timeout=1.0)
        self.socket.close()
