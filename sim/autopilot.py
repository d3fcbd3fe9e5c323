"""A PX4 stand-in that the real MAVSDK 4 flies over MAVLink (docs/mavsdk4.md).

The logic is pure and time-driven: :meth:`Autopilot.receive` takes one datagram and
:meth:`Autopilot.advance` steps the vehicle to ``now``, runs the flight modes and streams
telemetry when due; both write MAVLink packets to the ``sink`` they were given. The UDP adapter
(:func:`serve`) binds ``127.0.0.1:14580+i`` and sends to ``127.0.0.1:14540+i`` (PX4 SITL).

PX4's parts that matter to a companion: HOLD, TAKEOFF, LAND, RTL and OFFBOARD; OFFBOARD is refused
unless setpoints have streamed for ``offboard_warmup_s``; when they stop for ``COM_OF_LOSS_T`` the
vehicle falls back to HOLD. Malformed or unexpected MAVLink is counted and ignored.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections import Counter, deque
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, cast

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from companion.errors import SimulationError
from sim.vehicle import Limits, Setpoint, State, step

OFFBOARD = 0x00060000
HOLD = 0x03040000
TAKEOFF = 0x02040000
LAND = 0x06040000
RTL = 0x05040000
POSCTL = 0x00030000
MODE_NAMES = {
    OFFBOARD: "OFFBOARD",
    HOLD: "HOLD",
    TAKEOFF: "TAKEOFF",
    LAND: "LAND",
    RTL: "RTL",
    POSCTL: "POSCTL",
}

SENSORS = 0x1 | 0x2 | 0x4 | 0x8 | 0x20  # gyro, accel, mag, baro, GPS
EARTH_RADIUS_M = 6_378_137.0
STREAM_GAP_S = 0.5
"""A pause in setpoints longer than this starts a new stream (for the OFFBOARD warm-up)."""

DEFAULT_INTERVALS_S = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.02,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.02,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 0.02,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.2,
}


class Sink(Protocol):
    def write(self, packet: bytes) -> None: ...


@dataclass(frozen=True)
class AutopilotConfig:
    instance: int = 0
    start: tuple[float, float] = (0.0, 0.0)
    """Where the vehicle boots, [north, east] in the local frame; also home [m]."""
    origin_lat_deg: float = 47.397742  # PX4 SITL's default origin
    origin_lon_deg: float = 8.545594
    origin_alt_m: float = 488.0
    takeoff_alt_m: float = 2.5
    offboard_loss_s: float = 1.0
    offboard_warmup_s: float = 1.0
    land_speed_mps: float = 0.7
    disarm_after_land_s: float = 2.0
    physics_dt_s: float = 0.01
    limits: Limits = field(default_factory=Limits)
    streams: bool = True
    """Stream telemetry over MAVLink (lockstep reads the state instead, and turns this off)."""

    @property
    def sysid(self) -> int:
        return 1 + self.instance


class Autopilot:
    """The stub's state and rules; no I/O of its own."""

    def __init__(self, config: AutopilotConfig, sink: Sink, now: float) -> None:
        self.config = config
        self.mav = mavlink.MAVLink(sink, srcSystem=config.sysid, srcComponent=1)
        self.boot = now
        self.time = now
        self.state = State.at(*config.start)
        self.armed = False
        self.mode = HOLD
        self.hold_point = self.state.position.copy()
        self.setpoint: Setpoint | None = None
        self.setpoint_time = -math.inf
        self.stream_since = -math.inf
        self.landed_since: float | None = now
        self.rtl_phase = ""
        self.params: dict[str, float] = {
            "MIS_TAKEOFF_ALT": config.takeoff_alt_m,
            "COM_OF_LOSS_T": config.offboard_loss_s,
            "RTL_RETURN_ALT": config.takeoff_alt_m,
        }
        self.intervals = dict(DEFAULT_INTERVALS_S)
        self.due = dict.fromkeys(self.intervals, now)
        self.counters: Counter[str] = Counter()
        self.requested: deque[int] = deque()
        """Messages a command asked for, sent after its ACK."""
        self.unexpected_types: Counter[str] = Counter()
        self.setpoint_log: deque[tuple[float, Setpoint]] = deque(maxlen=2000)
        """The last setpoints received, with their times: what the companion really sent."""
        self.mode_changes: list[tuple[float, str, str]] = []
        """(time, mode, why) for every mode change."""

    # -- what the outside sees -------------------------------------------------------------

    @property
    def mode_name(self) -> str:
        return MODE_NAMES[self.mode]

    @property
    def on_ground(self) -> bool:
        return bool(self.state.position[2] >= -0.02 and abs(self.state.velocity[2]) < 0.2)

    # -- input -----------------------------------------------------------------------------

    def receive(self, datagram: bytes, now: float) -> None:
        """Handle one UDP datagram: every MAVLink packet in it, counting what is not usable."""
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        try:
            messages = parser.parse_buffer(datagram) or []
        except Exception:  # pymavlink raises bare MAVError and friends on hostile input
            messages = []
        good = [m for m in messages if not isinstance(m, mavlink.MAVLink_bad_data)]
        if parser.total_receive_errors or len(good) < len(messages) or not good:
            self.counters["malformed"] += 1  # once per datagram
        for message in good:
            try:
                self._dispatch(message, now)
            except (ValueError, TypeError, OverflowError):  # NaN where a number must be whole
                self.counters["malformed"] += 1

    def _dispatch(self, message: Any, now: float) -> None:
        kind = message.get_type()
        target = getattr(message, "target_system", self.config.sysid)
        if target not in (0, self.config.sysid):
            self.counters["not_for_us"] += 1
            return
        handler = {
            "HEARTBEAT": lambda m, t: None,
            "PING": self._ping,
            "COMMAND_LONG": self._command,
            "COMMAND_INT": self._command,
            "SET_POSITION_TARGET_LOCAL_NED": self._setpoint,
            "PARAM_REQUEST_LIST": self._param_list,
            "PARAM_REQUEST_READ": self._param_read,
            "PARAM_SET": self._param_set,
        }.get(kind)
        if handler is None:
            self.counters["unexpected"] += 1
            self.unexpected_types[kind] += 1
            return
        handler(message, now)

    def _ping(self, m: Any, now: float) -> None:
        if m.target_system == 0:  # a request; a reply names its target
            self.mav.ping_send(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent())

    def _setpoint(self, m: Any, now: float) -> None:
        if m.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            self.counters["unexpected"] += 1
            return
        mask = m.type_mask
        values = (m.x, m.y, m.z, m.vx, m.vy, m.vz, m.yaw)
        position = None if mask & 0b111 == 0b111 else np.array([m.x, m.y, m.z])
        velocity = None if mask & 0b111000 == 0b111000 else np.array([m.vx, m.vy, m.vz])
        yaw = None if mask & (1 << 10) else float(m.yaw)
        used = [
            v
            for v, keep in zip(
                values,
                (position is not None,) * 3 + (velocity is not None,) * 3 + (yaw is not None,),
                strict=True,
            )
            if keep
        ]
        if not all(math.isfinite(v) for v in used) or (position is None and velocity is None):
            self.counters["bad_setpoint"] += 1
            return
        self.offboard_setpoint(Setpoint(position, velocity, yaw), now)

    def offboard_setpoint(self, setpoint: Setpoint, now: float) -> None:
        """An offboard setpoint (checked finite), as SET_POSITION_TARGET_LOCAL_NED brings it."""
        if now - self.setpoint_time > STREAM_GAP_S:
            self.stream_since = now
        self.setpoint = setpoint
        self.setpoint_time = now
        self.counters["setpoints"] += 1
        self.setpoint_log.append((now, self.setpoint))

    def _ack(self, m: Any, result: int) -> None:
        self.mav.command_ack_send(m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent())

    def _command(self, m: Any, now: float) -> None:
        params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._ack(m, self.command(m.command, params, now))
        self._send_requested(now)  # what a request asked for follows its ACK

    def _send_requested(self, now: float) -> None:
        while self.requested:
            self._send(self.requested.popleft(), now)

    def command(self, command: int, params: tuple[float, ...], now: float) -> int:
        """Carry out a MAVLink command (COMMAND_LONG or COMMAND_INT); the MAV_RESULT."""
        self.counters["commands"] += 1
        accepted, denied = int(mavlink.MAV_RESULT_ACCEPTED), int(mavlink.MAV_RESULT_DENIED)
        p1, p2, p3, _, _, _, p7 = params
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            wanted = int(p1)
            if wanted in self.intervals or wanted in (148, 242):
                self.requested.append(wanted)
                return accepted
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.requested.append(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            return accepted
        if command == 410:  # MAV_CMD_GET_HOME_POSITION, older clients
            self.requested.append(mavlink.MAVLINK_MSG_ID_HOME_POSITION)
            return accepted
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return accepted if self._set_interval(int(p1), p2, now) else denied
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return accepted if self._arm(p1 == 1, p2 == 21196, now) else denied
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            if not (self.armed and self.on_ground):
                return denied
            if math.isfinite(p7) and p7 > 0:
                self.params["MIS_TAKEOFF_ALT"] = p7 - self.config.origin_alt_m
            self._set_mode(TAKEOFF, now, "takeoff command")
            return accepted
        if command == mavlink.MAV_CMD_NAV_LAND:
            return accepted if self._set_mode(LAND, now, "land command") else denied
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return accepted if self._set_mode(RTL, now, "rtl command") else denied
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            return self._requested_mode((int(p2) << 16) | (int(p3) << 24), now)
        self.counters["unsupported_command"] += 1
        return int(mavlink.MAV_RESULT_UNSUPPORTED)

    def _requested_mode(self, custom: int, now: float) -> int:
        if custom not in MODE_NAMES or custom == POSCTL:
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        if custom == OFFBOARD:
            fresh = now - self.setpoint_time < STREAM_GAP_S
            warm = now - self.stream_since >= self.config.offboard_warmup_s
            if not (fresh and warm and self.armed):
                self.counters["offboard_refused"] += 1
                return int(mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
        if custom == TAKEOFF and not (self.armed and self.on_ground):
            return int(mavlink.MAV_RESULT_DENIED)
        if custom in (LAND, RTL) and not self.armed:
            return int(mavlink.MAV_RESULT_DENIED)
        self._set_mode(custom, now, "mode command")
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _set_interval(self, message_id: int, interval_us: float, now: float) -> bool:
        if message_id not in DEFAULT_INTERVALS_S:
            return False
        if interval_us == 0:
            self.intervals[message_id] = DEFAULT_INTERVALS_S[message_id]
        elif interval_us < 0:
            self.intervals[message_id] = math.inf
        else:
            self.intervals[message_id] = interval_us / 1e6
        self.due[message_id] = now + (
            0.0 if math.isfinite(self.intervals[message_id]) else math.inf
        )
        return True

    def _arm(self, arm: bool, force: bool, now: float) -> bool:
        if arm:
            if self.armed:
                return True
            if not self.on_ground and not force:
                return False
            self.armed = True
            self.hold_point = self.state.position.copy()
            self._heartbeat()
            self._send(mavlink.MAVLINK_MSG_ID_HOME_POSITION, now)
            return True
        if not self.on_ground and not force:
            return False
        self._disarm(now, "disarm command")
        return True

    def _disarm(self, now: float, why: str) -> None:
        self.armed = False
        position = self.state.position.copy()
        position[2] = 0.0
        self.state = replace(self.state, position=position, velocity=np.zeros(3))
        self._set_mode(HOLD, now, why)
        self._heartbeat()

    def _param_value(self, name: str) -> None:
        names = sorted(self.params)
        self.mav.param_value_send(
            name.encode(),
            self.params[name],
            mavlink.MAV_PARAM_TYPE_REAL32,
            len(names),
            names.index(name),
        )

    def _param_list(self, m: Any, now: float) -> None:
        for name in sorted(self.params):
            self._param_value(name)

    def _param_read(self, m: Any, now: float) -> None:
        names = sorted(self.params)
        name = (
            m.param_id
            if m.param_index < 0
            else names[m.param_index]
            if m.param_index < len(names)
            else None
        )
        if name in self.params:
            self._param_value(name)
        else:
            self.counters["unknown_param"] += 1

    def _param_set(self, m: Any, now: float) -> None:
        if m.param_id not in self.params or not math.isfinite(m.param_value):
            self.counters["unknown_param"] += 1
            return
        self.params[m.param_id] = float(m.param_value)
        self._param_value(m.param_id)

    # -- time ------------------------------------------------------------------------------

    def _set_mode(self, mode: int, now: float, why: str) -> bool:
        if mode in (LAND, RTL, TAKEOFF) and not self.armed:
            return False
        if mode != self.mode:
            self.mode = mode
            self.mode_changes.append((now, MODE_NAMES[mode], why))
            self.hold_point = self.state.position.copy()
            self.rtl_phase = "climb" if mode == RTL else ""
            self._heartbeat()
        return True

    def _target(self, now: float) -> Setpoint:
        """What the vehicle follows in the current mode."""
        position = self.state.position
        if self.mode == OFFBOARD and self.setpoint is not None:
            return self.setpoint
        if self.mode == TAKEOFF:
            goal = self.hold_point.copy()
            goal[2] = -self.params["MIS_TAKEOFF_ALT"]
            if abs(position[2] - goal[2]) < 0.1:
                self._set_mode(HOLD, now, "takeoff altitude reached")
            return Setpoint(position=goal)
        if self.mode == LAND:
            return Setpoint(
                position=np.array([*self.hold_point[:2], 0.0]),
                velocity=np.array([0.0, 0.0, self.config.land_speed_mps]),
            )
        if self.mode == RTL:
            return self._rtl(now)
        return Setpoint(position=self.hold_point)

    def _rtl(self, now: float) -> Setpoint:
        position = self.state.position
        home = np.array([*self.config.start, 0.0])
        altitude = -max(self.params["RTL_RETURN_ALT"], -position[2])
        if self.rtl_phase == "climb":
            if position[2] <= altitude + 0.2:
                self.rtl_phase = "return"
            return Setpoint(position=np.array([*self.hold_point[:2], altitude]))
        if self.rtl_phase == "return":
            if np.hypot(*(position[:2] - home[:2])) < 0.3:
                self._set_mode(LAND, now, "rtl home reached")
                self.hold_point = np.array([*home[:2], position[2]])  # land on home itself
            return Setpoint(position=np.array([*home[:2], position[2]]))
        return Setpoint(position=self.hold_point)

    def advance(self, now: float) -> None:
        """Step the vehicle to ``now`` at the fixed physics step; stream what is due."""
        self._send_requested(now)
        dt = self.config.physics_dt_s
        while self.time + dt <= now:
            self.time += dt
            self._physics(self.time)
        for message_id, interval in self.intervals.items():
            if self.config.streams and now >= self.due[message_id]:
                self._send(message_id, now)
                self.due[message_id] = max(self.due[message_id] + interval, now)

    def _physics(self, t: float) -> None:
        if self.mode == OFFBOARD and t - self.setpoint_time > self.params["COM_OF_LOSS_T"]:
            self.counters["offboard_lost"] += 1
            self._set_mode(HOLD, t, "offboard setpoints lost (COM_OF_LOSS_T)")
        if not self.armed:
            return
        self.state = step(self.state, self._target(t), self.config.limits, self.config.physics_dt_s)
        if self.on_ground and self.mode == LAND:
            self.landed_since = self.landed_since if self.landed_since is not None else t
            if t - self.landed_since >= self.config.disarm_after_land_s:
                self._disarm(t, "landed: auto-disarm")
        else:
            self.landed_since = t if self.on_ground else None

    # -- output ----------------------------------------------------------------------------

    def _heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        self.mav.heartbeat_send(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, self.mode, status
        )

    def geodetic(self, north: float, east: float) -> tuple[int, int]:
        """Latitude and longitude [1e-7 deg] of a local point (flat earth about the origin)."""
        lat0 = math.radians(self.config.origin_lat_deg)
        lat = self.config.origin_lat_deg + math.degrees(north / EARTH_RADIUS_M)
        lon = self.config.origin_lon_deg + math.degrees(east / (EARTH_RADIUS_M * math.cos(lat0)))
        return round(lat * 1e7), round(lon * 1e7)

    def _send(self, message_id: int, now: float) -> None:
        boot_ms = int((now - self.boot) * 1e3) & 0xFFFFFFFF
        s = self.state
        (n, e, d), (vn, ve, vd) = s.position, s.velocity
        if message_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            self._heartbeat()
        elif message_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            self.mav.local_position_ned_send(boot_ms, n, e, d, vn, ve, vd)
        elif message_id == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            lat, lon = self.geodetic(n, e)
            alt = round((self.config.origin_alt_m - d) * 1e3)
            heading = round(math.degrees(s.yaw) * 100) % 36000
            self.mav.global_position_int_send(
                boot_ms,
                lat,
                lon,
                alt,
                round(-d * 1e3),
                round(vn * 100),
                round(ve * 100),
                round(vd * 100),
                heading,
            )
        elif message_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
            an, ae = s.acceleration[0], s.acceleration[1]
            forward = an * math.cos(s.yaw) + ae * math.sin(s.yaw)
            right = -an * math.sin(s.yaw) + ae * math.cos(s.yaw)
            self.mav.attitude_send(
                boot_ms, math.atan2(right, 9.81), -math.atan2(forward, 9.81), s.yaw, 0.0, 0.0, 0.0
            )
        elif message_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            health = SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
            self.mav.sys_status_send(health, health, health, 0, 16000, -1, -1, 0, 0, 0, 0, 0, 0)
        elif message_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            self.mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_UNDEFINED, self.landed_state)
        elif message_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            hn, he = self.config.start
            lat, lon = self.geodetic(hn, he)
            self.mav.home_position_send(
                lat,
                lon,
                round(self.config.origin_alt_m * 1e3),
                hn,
                he,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
            )
        elif message_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            capabilities = (
                mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            )
            self.mav.autopilot_version_send(
                capabilities,
                0x010E0000,
                0,
                0,
                0,
                [0] * 8,
                [0] * 8,
                [0] * 8,
                0,
                0,
                self.config.sysid,
            )

    @property
    def landed_state(self) -> int:
        if self.on_ground:
            return int(mavlink.MAV_LANDED_STATE_ON_GROUND)
        if self.mode == TAKEOFF:
            return int(mavlink.MAV_LANDED_STATE_TAKEOFF)
        if self.mode == LAND:
            return int(mavlink.MAV_LANDED_STATE_LANDING)
        return int(mavlink.MAV_LANDED_STATE_IN_AIR)


class _Datagrams(asyncio.DatagramProtocol):
    """UDP in and out: packets go to the PX4-convention peer and to whoever has written to us."""

    def __init__(self, peer: tuple[str, int]) -> None:
        self.peers = {peer}
        self.transport: asyncio.DatagramTransport | None = None
        self.autopilot: Autopilot | None = None
        self.muted = False
        """A cut radio link: nothing in, nothing out (the vehicle flies on)."""

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = cast(asyncio.DatagramTransport, transport)  # selector's is no subclass

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        if self.muted:
            return
        self.peers.add((str(addr[0]), int(addr[1])))
        if self.autopilot is not None:
            self.autopilot.receive(data, asyncio.get_running_loop().time())

    def write(self, packet: bytes) -> None:
        if self.transport is not None and not self.muted:
            for peer in self.peers:
                self.transport.sendto(packet, peer)


def ports(instance: int) -> tuple[int, int]:
    """``(bind, peer)``: the autopilot binds 14580+i and sends to 14540+i (PX4 SITL)."""
    return 14580 + instance, 14540 + instance


class AutopilotServer:
    """The stub on UDP loopback, stepped in real time: ``async with AutopilotServer(c) as s:``."""

    def __init__(self, config: AutopilotConfig) -> None:
        self.config = config
        self._transport: asyncio.DatagramTransport | None = None
        self._task: asyncio.Task[None] | None = None
        self.autopilot: Autopilot

    async def __aenter__(self) -> AutopilotServer:
        loop = asyncio.get_running_loop()
        bind, peer = ports(self.config.instance)
        try:
            self._transport, protocol = await loop.create_datagram_endpoint(
                lambda: _Datagrams(("127.0.0.1", peer)), local_addr=("127.0.0.1", bind)
            )
        except OSError as exc:
            raise SimulationError(
                f"cannot open the simulator's MAVLink port udp 127.0.0.1:{bind} "
                f"({exc.strerror}); is another simulation running? pick another --instance"
            ) from None
        self.autopilot = Autopilot(self.config, protocol, loop.time())
        protocol.autopilot = self.autopilot
        self._protocol = protocol
        self._task = asyncio.create_task(self._run(), name=f"autopilot-{self.config.instance}")
        return self

    def cut_link(self, cut: bool) -> None:
        """Fault injection: drop every datagram both ways while ``cut``."""
        self._protocol.muted = cut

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
        if self._transport is not None:
            self._transport.close()
