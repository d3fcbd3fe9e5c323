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
import json
import math
import threading
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Sequence
from dataclasses import replace
from typing import Any

import mavsdk
import numpy as np
from mavsdk.asyncio import Configuration, Mavsdk
from mavsdk.asyncio.exceptions import MavsdkConnectionError
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync, MavlinkMessage
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw, VelocityNedYaw
from mavsdk.asyncio.plugins.param_server import ParamServerAsync
from mavsdk.asyncio.plugins.telemetry import StatusTextType, TelemetryAsync

from companion.core.companion import VehicleAction
from companion.core.mission import Action
from companion.core.types import Setpoint, Telemetry
from companion.errors import AutopilotLinkError, LinkError

OWN_SYSTEM_ID = 1
"""MAVSDK's own system id (its default for a companion computer)."""
OBSTACLE_AVOIDANCE = 196
"""``MAV_COMP_ID_OBSTACLE_AVOIDANCE``: the companion's component id on the link."""

DISCOVERY_PERIOD_S = 0.1
"""How often the systems MAVSDK has heard are looked through for ours, until it appears."""
WARNING = StatusTextType.WARNING.value
"""The STATUSTEXT severity from which the autopilot's words are a notice to act on."""
WATCH_PERIOD_S = 1.0
"""How often, once flying, the systems heard are looked through for strangers (on status)."""


class VehicleLink:
    """One autopilot through MAVSDK."""

    def __init__(
        self, url: str, clock: Callable[[], float] = time.time, system_id: int = 1
    ) -> None:
        """``clock`` stamps the telemetry: the daemon's one clock. Only the autopilot with
        ``system_id`` is flown; other systems heard on the link are counted and ignored."""
        self.url = url
        self.clock = clock
        self.system_id = system_id
        self.ignored_systems: set[int] = set()
        self._latest = Telemetry.unknown()
        self._latest_lock = threading.Lock()  # MAVSDK's thread updates it too
        self._client: Mavsdk | None = None
        self.parameters: ParamServerAsync | None = None
        self._stack = contextlib.AsyncExitStack()
        self.system: Any = None

    async def __aenter__(self) -> VehicleLink:
        mavsdk.log_subscribe(lambda *args: True)  # MAVSDK's own log is noise on a service
        # PX4-Avoidance's ids: the system's obstacle avoidance (PX4's COM_OBS_AVOID looked for it)
        config = Configuration.create_manual(OWN_SYSTEM_ID, OBSTACLE_AVOIDANCE, True)
        client = await self._stack.enter_async_context(Mavsdk(config))
        try:
            await client.add_any_connection(self.url)
        except MavsdkConnectionError as exc:
            await self._stack.aclose()
            check = (
                "is the device there, and may this user open it? (the service: `companion "
                "service install` grants the configured port)"
                if self.url.startswith("serial://")
                else "is another program using that port?"
            )
            why = f"cannot open the autopilot link {self.url} ({exc}): {check}"
            raise AutopilotLinkError(why) from None
        self._client = client
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self._stack.aclose()

    async def wait_for_autopilot(self, timeout_s: float) -> bool:
        """Until the configured autopilot is heard (True) or ``timeout_s`` passes (False). A
        heartbeat from another system id, even first, never binds the link to it; once bound it
        stays bound (its telemetry subscriptions live as long as the link), so a second call
        returns True at once."""
        if self.system is not None:
            return True
        try:
            async with asyncio.timeout(timeout_s):
                while (found := await self._ours()) is None:
                    await asyncio.sleep(DISCOVERY_PERIOD_S)
        except TimeoutError:
            return False
        self.system = system = found
        self.telemetry_plugin = TelemetryAsync(system)
        self.action = ActionAsync(system)
        self.offboard = OffboardAsync(system)  # kept for the whole flight (docs/mavsdk4.md)
        self.direct = MavlinkDirectAsync(system)
        self._update(connected=True)
        self._follow_position_and_attitude()
        return True

    def _follow_position_and_attitude(self) -> None:
        """Position and attitude (50 Hz each from PX4 on an onboard link) taken on MAVSDK's own
        thread, stamped as they arrive, for as long as the link lives: the async wrapper's
        streams wake the event loop for every sample, 100 wake-ups a second for values the tick
        reads 20 times. (Unsubscribing while samples arrive crashed libmavsdk here; the
        plugin's end, with the link's, unsubscribes them.)"""
        plugin, update = self.telemetry_plugin._plugin, self._update  # the synchronous plugin

        def position(pv: Any, _: object) -> None:
            p, v = pv.position, pv.velocity
            update(
                position=np.array([p.north_m, p.east_m, p.down_m]),
                velocity=np.array([v.north_m_s, v.east_m_s, v.down_m_s]),
                stamp_s=self.clock(),
            )

        def attitude(a: Any, _: object) -> None:
            update(yaw=math.radians(a.yaw_deg))

        plugin.subscribe_position_velocity_ned(position)
        plugin.subscribe_attitude_euler(attitude)

    async def _ours(self) -> Any:
        """The configured autopilot among the systems MAVSDK has heard, or None."""
        assert self._client is not None
        found = None
        for system in await self._client.get_systems():  # all of them: each stranger noted
            sysid = await system.get_system_id()
            if sysid != self.system_id:
                self.ignored_systems.add(sysid)
            elif found is None and await system.has_autopilot():
                found = system
        return found

    @property
    def telemetry(self) -> Telemetry:
        return self._latest

    def _update(self, **values: Any) -> None:
        with self._latest_lock:
            self._latest = replace(self._latest, **values)

    async def stream_telemetry(self) -> None:
        """Keep :attr:`telemetry` current (position and attitude keep themselves); runs until
        cancelled."""
        t, update = self.telemetry_plugin, self._update

        def armed(value: bool) -> None:
            update(armed=value)

        def mode(m: Any) -> None:
            update(flight_mode=m.name)

        def in_air(value: bool) -> None:
            update(in_air=value)

        def health(h: Any) -> None:
            update(healthy=bool(h.is_armable and h.is_local_position_ok))

        def connection(up: bool) -> None:
            update(connected=up)

        def battery(b: Any) -> None:
            update(battery=b.remaining_percent / 100)

        def notice(text: Any) -> None:
            if text.type.value >= WARNING:
                update(notice=text.text[:200], notice_stamp_s=self.clock())

        async with asyncio.TaskGroup() as group:
            for stream, apply in (
                (t.subscribe_armed(), armed),
                (t.subscribe_flight_mode(), mode),
                (t.subscribe_in_air(), in_air),
                (t.subscribe_health(), health),
                (self.system.is_connected_state(), connection),
                (t.subscribe_battery(), battery),
                (t.subscribe_status_text(), notice),
            ):
                group.create_task(_follow(stream, apply))
            group.create_task(self._watch_others())

    async def _watch_others(self) -> None:
        """Keep :attr:`ignored_systems` current: every system heard that is not ours."""
        while True:
            await self._ours()
            await asyncio.sleep(WATCH_PERIOD_S)

    async def _call(self, what: str, call: Callable[[], Awaitable[Any]]) -> None:
        try:
            await call()
        except Exception as exc:  # MAVSDK raises its own error per plugin; all mean "refused"
            result = getattr(getattr(exc, "result", None), "name", None) or str(exc)
            raise LinkError(f"{what}: {result}") from exc

    async def perform(self, request: VehicleAction) -> None:
        """Ask the autopilot for ``request``; :class:`LinkError` if it refuses or is silent."""
        action = request.action
        if action == Action.TAKEOFF and request.altitude_m is not None:
            altitude = request.altitude_m
            await self._call(
                "set takeoff altitude", lambda: self.action.set_takeoff_altitude(altitude)
            )
        call = {
            Action.ARM: self.action.arm,
            Action.TAKEOFF: self.action.takeoff,
            Action.LAND: self.action.land,
            Action.HOLD: self.action.hold,
            Action.START_OFFBOARD: self.offboard.start,
        }[action]
        await self._call(action.value, call)

    async def send(self, sp: Setpoint) -> None:
        """Position + velocity feed-forward (:func:`_mavsdk_setpoint`)."""
        position, velocity = _mavsdk_setpoint(sp)
        await self._call(
            "setpoint", lambda: self.offboard.set_position_velocity_ned(position, velocity)
        )

    async def serve_parameters(
        self, values: dict[str, float], changed: Callable[[str, float], None]
    ) -> None:
        """Serve ``values`` as this component's MAVLink parameters (MAVSDK's param server, the
        plain protocol ground stations speak) and hand each value a ground station sets to
        ``changed``; runs until cancelled."""
        assert self._client is not None
        component = await self._client.server_component_by_id(OBSTACLE_AVOIDANCE)
        self.parameters = server = ParamServerAsync(component)
        await self._call("parameter protocol", lambda: server.set_protocol(False))
        for name, value in values.items():
            await self.provide_parameter(name, value)
        async for parameter in server.subscribe_changed_param_float():
            changed(parameter.name, float(parameter.value))

    async def provide_parameter(self, name: str, value: float) -> None:
        """Say ``value`` is in force for ``name`` (after a refused set: the old one again)."""
        if self.parameters is not None:
            server = self.parameters
            await self._call(f"parameter {name}", lambda: server.provide_param_float(name, value))

    async def send_message(self, name: str, fields: dict[str, object]) -> None:
        """Through MAVSDK's ``mavlink_direct``, from the companion's own ids."""
        message = MavlinkMessage(name, 0, 0, 0, 0, json.dumps(fields))
        await self._call(name.lower(), lambda: self.direct.send_message(message))

    async def receive_messages(
        self, names: Sequence[str], deliver: Callable[[str, bytes, float], None]
    ) -> None:
        """Hand ``deliver`` each of the autopilot's messages named in ``names``: the name, its
        fields as ``mavlink_direct`` gives them (JSON) and its arrival; runs until cancelled."""

        async def follow(name: str) -> None:
            async for message in self.direct.subscribe_message(name):
                deliver(name, message.fields_json.encode(), self.clock())

        async with asyncio.TaskGroup() as group:
            for name in names:
                group.create_task(follow(name))

    def send_now(self, sp: Setpoint) -> None:
        """The same, blocking, from any thread (the stall guard's, when the loop is stuck). It
        uses the plugin inside the async wrapper: a second Offboard plugin would stream too."""
        position, velocity = _mavsdk_setpoint(sp)
        try:
            self.offboard._plugin.set_position_velocity_ned(position, velocity)
        except Exception as exc:
            raise LinkError(f"brake setpoint: {exc}") from exc


def _mavsdk_setpoint(sp: Setpoint) -> tuple[PositionNedYaw, VelocityNedYaw]:
    """The setpoint as MAVSDK's offboard plugin takes it: yaw in degrees."""
    yaw = math.degrees(sp.yaw)
    position = PositionNedYaw(*(float(v) for v in sp.position), yaw)
    velocity = VelocityNedYaw(*(float(v) for v in sp.velocity), yaw)
    return position, velocity


async def _follow(stream: AsyncIterator[Any], apply: Callable[[Any], None]) -> None:
    async for item in stream:
        apply(item)
