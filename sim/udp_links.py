"""The autopilot stub's MAVLink links on UDP loopback, as PX4 SITL opens them per instance.

The API (offboard) link binds ``14580+i`` and sends to ``14540+i``, where MAVSDK listens; the
ground-station link binds ``18570+i`` and sends to ``14550``, where QGroundControl and MAVProxy
listen. Each link answers the peer it last heard from (PX4's UDP link follows its remote), so a
ground station's replies never go to the companion, nor the companion's to the ground station.
"""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path
from typing import Any, cast

from companion.errors import SimulationError
from sim.autopilot import Autopilot, AutopilotConfig
from sim.serial_link import PtyLink

GCS_PORT = 14550
"""Where PX4 SITL sends its ground-station link (QGroundControl's default)."""


def ports(instance: int) -> tuple[int, int]:
    """``(bind, peer)`` of the API link: binds 14580+i and sends to 14540+i (PX4 SITL)."""
    return 14580 + instance, 14540 + instance


def gcs_ports(instance: int, gcs_port: int = GCS_PORT) -> tuple[int, int]:
    """``(bind, peer)`` of the ground-station link: binds 18570+i and sends to ``gcs_port``."""
    return 18570 + instance, gcs_port


class _Link(asyncio.DatagramProtocol):
    """One UDP link: datagrams in go to the autopilot, packets out go to the last peer heard."""

    def __init__(self, name: str, peer: tuple[str, int]) -> None:
        self.name = name
        self.peer = peer
        self.transport: asyncio.DatagramTransport | None = None
        self.autopilot: Autopilot | None = None
        self.muted = False
        """A cut radio link: nothing in, nothing out (the vehicle flies on)."""

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = cast(asyncio.DatagramTransport, transport)  # selector's is no subclass

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        if self.muted:
            return
        self.peer = (str(addr[0]), int(addr[1]))
        if self.autopilot is not None:
            self.autopilot.receive(data, asyncio.get_running_loop().time(), self.name)

    def write(self, packet: bytes) -> None:
        if self.transport is not None and not self.muted:
            self.transport.sendto(packet, self.peer)


class AutopilotServer:
    """The stub on UDP loopback, stepped in real time: ``async with AutopilotServer(c) as s:``.

    ``gcs_port``: where the ground-station link sends (14550; a test gives a free port)."""

    def __init__(
        self, config: AutopilotConfig, gcs_port: int = GCS_PORT, serial: Path | None = None
    ) -> None:
        """``serial``: the API link on a pseudo-terminal linked there instead of on UDP."""
        self.config = config
        self.gcs_port = gcs_port
        self.serial = serial
        self._transports: list[asyncio.DatagramTransport] = []
        self._links: dict[str, _Link | PtyLink] = {}
        self._pty: PtyLink | None = None
        self._task: asyncio.Task[None] | None = None
        self.autopilot: Autopilot

    async def __aenter__(self) -> AutopilotServer:
        loop = asyncio.get_running_loop()
        wanted = {"gcs": gcs_ports(self.config.instance, self.gcs_port)}
        if self.serial is None:
            wanted["api"] = ports(self.config.instance)
        else:
            self._pty = PtyLink(self.serial)
            self._links["api"] = self._pty
        for name, (bind, peer) in wanted.items():
            try:
                transport, link = await loop.create_datagram_endpoint(
                    lambda n=name, p=peer: _Link(n, ("127.0.0.1", p)),  # type: ignore[misc]
                    local_addr=("127.0.0.1", bind),
                )
            except OSError as exc:
                await self.__aexit__()
                raise SimulationError(
                    f"cannot open the simulator's MAVLink port udp 127.0.0.1:{bind} "
                    f"({exc.strerror}); is another simulation running? pick another --instance"
                ) from None
            self._transports.append(transport)
            self._links[name] = link
        self.autopilot = Autopilot(self.config, dict(self._links), loop.time())
        for udp in self._links.values():
            if isinstance(udp, _Link):
                udp.autopilot = self.autopilot
        if self._pty is not None:
            autopilot = self.autopilot
            self._pty.on_packet = lambda packet: autopilot.receive(packet, loop.time(), "api")
            self._pty.start(loop)
        self._task = asyncio.create_task(self._run(), name=f"autopilot-{self.config.instance}")
        return self

    @property
    def autopilot_device(self) -> Path | None:
        """The pseudo-terminal the serial API link is on, if it is on one."""
        return self._pty.device if self._pty is not None else None

    def cut_link(self, cut: bool, link: str = "api") -> None:
        """Fault injection: drop every datagram both ways on ``link`` while ``cut``."""
        self._links[link].muted = cut

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            self.autopilot.advance(loop.time())
            await asyncio.sleep(self.config.physics_dt_s)

    async def __aexit__(self, *exc: object) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        for transport in self._transports:
            transport.close()
        self._transports.clear()
        if self._pty is not None:
            self._pty.close(asyncio.get_running_loop())
            self._pty = None
