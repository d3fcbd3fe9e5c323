"""The autopilot adapter: MAVSDK 4 (the native binding) behind a few methods.

Telemetry streams keep :attr:`VehicleLink.telemetry` current; actions and setpoints translate
MAVSDK's errors into :class:`LinkError`. MAVSDK reconnects by itself when heartbeats return;
this adapter only reports whether the link is up. ``docs/mavsdk4.md`` has the facts:
keep the offboard plugin alive for the whole flight, de-duplicate per-heartbeat streams, and
remember that MAVSDK re-sends the last setpoint forever (freshness is the daemon's job).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

import mavsdk
import numpy as np
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw, VelocityNedYaw
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from companion.governor import Setpoint


class LinkError(RuntimeError):
    """The autopilot refused or did not answer."""


@dataclass
class Telemetry:
    """The latest of everything the autopilot streams, with the monotonic time it came."""

    position: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    armed: bool = False
    flight_mode: str = "UNKNOWN"
    in_air: bool = False
    healthy: bool = False
    connected: bool = False
    stamp: float = -math.inf

    @property
    def altitude_m(self) -> float:
        return float(-self.position[2]) if math.isfinite(self.position[2]) else 0.0


class VehicleLink:
    """One autopilot through MAVSDK."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.telemetry = Telemetry()
        self._client: Mavsdk | None = None
        self._stack = contextlib.AsyncExitStack()
        self.system: Any = None

    async def __aenter__(self) -> VehicleLink:
        mavsdk.log_subscribe(lambda *args: True)  # MAVSDK's own log is noise on a service
        config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        client = await self._stack.enter_async_context(Mavsdk(config))
        await client.add_any_connection(self.url)
        self._client = client
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self._stack.aclose()

    async def wait_for_autopilot(self, timeout_s: float) -> bool:
        assert self._client is not None
        system = await self._client.first_autopilot(timeout_s=timeout_s)
        if system is None:
            return False
        self.system = system
        self.telemetry_plugin = TelemetryAsync(system)
        self.action = ActionAsync(system)
        self.offboard = OffboardAsync(system)  # kept for the whole flight (MAVSDK4.md)
        self.telemetry.connected = True
        return True

    async def stream_telemetry(self) -> None:
        """Keep :attr:`telemetry` current; runs until cancelled."""
        t, tel = self.telemetry_plugin, self.telemetry

        def position(pv: Any) -> None:
            tel.position = np.array([pv.position.north_m, pv.position.east_m, pv.position.down_m])
            tel.velocity = np.array(
                [pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s]
            )
            tel.stamp = time.monotonic()

        def attitude(a: Any) -> None:
            tel.yaw = math.radians(a.yaw_deg)

        def armed(value: bool) -> None:
            tel.armed = value

        def mode(m: Any) -> None:
            tel.flight_mode = m.name

        def in_air(value: bool) -> None:
            tel.in_air = value

        def health(h: Any) -> None:
            tel.healthy = bool(h.is_armable and h.is_local_position_ok)

        def connection(up: bool) -> None:
            tel.connected = up

        async with asyncio.TaskGroup() as group:
            for stream, apply in (
                (t.subscribe_position_velocity_ned(), position),
                (t.subscribe_attitude_euler(), attitude),
                (t.subscribe_armed(), armed),
                (t.subscribe_flight_mode(), mode),
                (t.subscribe_in_air(), in_air),
                (t.subscribe_health(), health),
                (self.system.is_connected_state(), connection),
            ):
                group.create_task(_follow(stream, apply))

    async def _call(self, what: str, call: Callable[[], Awaitable[Any]]) -> None:
        try:
            await call()
        except Exception as exc:  # MAVSDK raises its own error per plugin; all mean "refused"
            result = getattr(getattr(exc, "result", None), "name", None) or str(exc)
            raise LinkError(f"{what}: {result}") from exc

    async def arm(self) -> None:
        await self._call("arm", self.action.arm)

    async def takeoff(self, altitude_m: float) -> None:
        await self._call(
            "set takeoff altitude", lambda: self.action.set_takeoff_altitude(altitude_m)
        )
        await self._call("takeoff", self.action.takeoff)

    async def land(self) -> None:
        await self._call("land", self.action.land)

    async def hold(self) -> None:
        await self._call("hold", self.action.hold)

    async def send(self, sp: Setpoint) -> None:
        """Position + velocity feed-forward, yaw in degrees as MAVSDK wants it."""
        yaw = math.degrees(sp.yaw)
        position = PositionNedYaw(*(float(v) for v in sp.position), yaw)
        velocity = VelocityNedYaw(*(float(v) for v in sp.velocity), yaw)
        await self._call(
            "setpoint", lambda: self.offboard.set_position_velocity_ned(position, velocity)
        )

    def send_now(self, sp: Setpoint) -> None:
        """The same, blocking, from any thread (the stall guard's, when the loop is stuck). It
        uses the plugin inside the async wrapper: a second Offboard plugin would stream too."""
        yaw = math.degrees(sp.yaw)
        position = PositionNedYaw(*(float(v) for v in sp.position), yaw)
        velocity = VelocityNedYaw(*(float(v) for v in sp.velocity), yaw)
        try:
            self.offboard._plugin.set_position_velocity_ned(position, velocity)
        except Exception as exc:
            raise LinkError(f"brake setpoint: {exc}") from exc

    async def start_offboard(self) -> None:
        await self._call("start offboard", self.offboard.start)


async def _follow(stream: AsyncIterator[Any], apply: Callable[[Any], None]) -> None:
    async for item in stream:
        apply(item)
