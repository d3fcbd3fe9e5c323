"""A PX4 stand-in that the real MAVSDK 4 and ground stations fly over MAVLink.

The rules are pure and time-driven: :meth:`Autopilot.receive` takes one datagram from one link
and :meth:`Autopilot.advance` steps the vehicle to ``now``, runs the flight modes and failsafes
and streams telemetry when due; both write MAVLink to the links' sinks. A reply goes out on the
link its request came in on, addressed to its sender; heartbeats and STATUSTEXT go on every
link, and each link has its own message intervals (PX4 runs one MAVLink instance per link).
``sim/udp_links.py`` puts the links on UDP as PX4 SITL does; ``docs/px4-fidelity.md`` lists
what is modelled from which part of PX4, and what is not.

Modes: MANUAL, ALTCTL, POSCTL (with MANUAL_CONTROL sticks), HOLD, TAKEOFF, LAND, RTL, OFFBOARD.
Failsafes: offboard loss (``COM_OF_LOSS_T``, ``COM_OBL_RC_ACT``), position loss
(``COM_POS_FS_DELAY``), RC loss (``NAV_RCL_ACT``), battery (``COM_LOW_BAT_ACT``) and geofence
(``GF_ACTION``), the last three after ``COM_FAIL_ACT_T`` in HOLD, as PX4's failsafe framework
does. Malformed or unexpected MAVLink is counted and ignored.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from sim import px4_params
from sim.telemetry import send_message
from sim.vehicle import Limits, Setpoint, State, step

MANUAL = 0x00010000
ALTCTL = 0x00020000
POSCTL = 0x00030000
OFFBOARD = 0x00060000
HOLD = 0x03040000
TAKEOFF = 0x02040000
LAND = 0x06040000
RTL = 0x05040000
MODE_NAMES = {
    MANUAL: "MANUAL",
    ALTCTL: "ALTCTL",
    POSCTL: "POSCTL",
    OFFBOARD: "OFFBOARD",
    HOLD: "HOLD",
    TAKEOFF: "TAKEOFF",
    LAND: "LAND",
    RTL: "RTL",
}
STICK_MODES = {MANUAL, ALTCTL, POSCTL}
"""Modes flown by the pilot's sticks: they need manual control input."""
POSITION_MODES = {POSCTL, OFFBOARD, HOLD, TAKEOFF, RTL}
"""Modes that cannot run without a position estimate (LAND descends without one)."""
_FLAGS = mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
BASE_FLAGS = {
    MANUAL: _FLAGS | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
    ALTCTL: _FLAGS | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
    POSCTL: _FLAGS
    | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED,
}
"""HEARTBEAT base_mode flags by mode, as PX4's HEARTBEAT stream sets them (auto modes and
OFFBOARD: AUTO | GUIDED | STABILIZE)."""
AUTO_FLAGS = mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED | _FLAGS
STICK_DEADZONE = 0.05
BRAKED_MPS = 0.2
"""POSCTL locks the position once centred sticks have braked the vehicle below this."""
RC_PERIOD_S = 0.04
"""The simulated radio's MANUAL_CONTROL period (25 Hz, like QGroundControl's joystick)."""
FAILSAFE_ACTIONS = {1: HOLD, 2: RTL, 3: LAND}
"""NAV_RCL_ACT's values the stub carries out (0 disabled; terminate and lockdown are not)."""
EARTH_RADIUS_M = 6_378_137.0

COMPANION_COMPONENT = 196
"""``MAV_COMP_ID_OBSTACLE_AVOIDANCE``, the companion's component id (PX4-Avoidance's)."""
API_INTERVALS_S = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.02,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.02,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 0.02,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.2,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 2.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: math.inf,
    mavlink.MAVLINK_MSG_ID_ODOMETRY: math.inf,
}
"""The companion link's streams (PX4's ``onboard`` set, as far as the stub sends them)."""
GCS_INTERVALS_S = API_INTERVALS_S | {
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.2,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.2,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 0.25,
}
"""The ground station's streams (PX4's ``normal`` set, lighter)."""
ON_REQUEST = (mavlink.MAVLINK_MSG_ID_HOME_POSITION, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)


class Sink(Protocol):
    def write(self, packet: bytes) -> None: ...


@dataclass(frozen=True)
class Failure:
    """A failure a real vehicle has, from ``start`` to ``end`` on the autopilot's clock [s].

    ``gps``: no position estimate; ``rc``: the radio link is lost; ``battery``: the battery
    reads ``level`` (a fraction) from ``start``; ``arm``: a pre-arm check fails; ``mode``: a
    switch to ``mode`` (a PX4 mode name) is refused."""

    kind: str
    start: float
    end: float = math.inf
    level: float = 0.0
    mode: str = "OFFBOARD"

    def active(self, t: float) -> bool:
        return self.start <= t < self.end


@dataclass(frozen=True)
class AutopilotConfig:
    instance: int = 0
    start: tuple[float, float] = (0.0, 0.0)
    """Where the vehicle boots, [north, east] in the local frame; also home [m]."""
    origin_lat_deg: float = 47.397742  # PX4 SITL's default origin
    origin_lon_deg: float = 8.545594
    origin_alt_m: float = 488.0
    takeoff_alt_m: float = 2.5
    """MIS_TAKEOFF_ALT at boot (and the RTL altitude: a scenario flies low)."""
    params: Mapping[str, float] = field(default_factory=dict)
    """Parameters set at boot, by PX4 name (``{"COM_LOW_BAT_ACT": 3}``)."""
    rc: bool = False
    """A radio link: centred sticks at 25 Hz, as from a pilot who is not touching them."""
    failures: tuple[Failure, ...] = ()
    physics_dt_s: float = 0.01
    limits: Limits = field(default_factory=Limits)
    streams: bool = True
    """Stream telemetry over MAVLink (lockstep reads the state instead, and turns this off)."""

    @property
    def sysid(self) -> int:
        return 1 + self.instance

    def booting_params(self) -> dict[str, float]:
        values = {name: p.default for name, p in px4_params.PARAMS.items()}
        values |= {
            "MIS_TAKEOFF_ALT": self.takeoff_alt_m,
            "RTL_RETURN_ALT": self.takeoff_alt_m,
            "RTL_DESCEND_ALT": self.takeoff_alt_m,
            "MAV_SYS_ID": self.sysid,
        }
        for name, value in self.params.items():
            why = px4_params.check(name, value)
            if why:
                raise ValueError(why)
            values[name] = float(value)
        return values


@dataclass
class Link:
    """One MAVLink channel of the autopilot: its encoder (its own sequence) and streams."""

    mav: Any
    intervals: dict[int, float]
    defaults: dict[int, float]
    due: dict[int, float]


@dataclass
class Sticks:
    """MANUAL_CONTROL, normalised: pitch forward, roll right, throttle up, yaw right in [-1, 1]."""

    pitch: float = 0.0
    roll: float = 0.0
    throttle: float = 0.0
    yaw: float = 0.0


@dataclass
class PendingFailsafe:
    mode: int
    reason: str
    due: float


class Autopilot:
    """The stub's state and rules; no I/O of its own."""

    def __init__(
        self, config: AutopilotConfig, sinks: Sink | Mapping[str, Sink], now: float
    ) -> None:
        """``sinks``: one per link by name (``api``, ``gcs``); a single sink is the ``api``."""
        self.config = config
        named = {"api": sinks} if not isinstance(sinks, Mapping) else dict(sinks)
        self.links = {
            name: self._link(sink, GCS_INTERVALS_S if name == "gcs" else API_INTERVALS_S, now)
            for name, sink in named.items()
        }
        self.reply = next(iter(self.links.values()))
        """The link the message being handled came in on."""
        self.boot = now
        self.time = now
        self.state = State.at(*config.start)
        self.armed = False
        self.mode = HOLD
        self.hold_point = self.state.position.copy()
        self.setpoint: Setpoint | None = None
        self.setpoint_time = -math.inf
        self.landed_since: float | None = now
        self.rtl_phase = ""
        self.params = config.booting_params()
        self.takeoff_altitude_m = self.params["MIS_TAKEOFF_ALT"]
        """Above home, for the take-off in progress (NAV_TAKEOFF's, or MIS_TAKEOFF_ALT)."""
        self.sticks = Sticks()
        self.sticks_time = -math.inf
        self.rc_seen = False
        self.manual_yaw = 0.0
        self.battery = 1.0
        self.battery_floor = 1.0
        self.battery_failed: set[int] = set()
        self.battery_failures = [
            (i, f) for i, f in enumerate(config.failures) if f.kind == "battery"
        ]
        """The scenario's battery failures, by their place among its failures."""
        self.position_lost_since: float | None = None
        self.pending: PendingFailsafe | None = None
        self.latched: set[str] = set()
        """Failsafe conditions that have acted and not cleared since (each acts once)."""
        self.injected: set[str] = set()
        """Failures injected with MAV_CMD_INJECT_FAILURE (``gps``, ``rc``)."""
        self.scheduled = frozenset(f.kind for f in config.failures)
        """The kinds of failure the scenario schedules (asked about several times a step)."""
        self.counters: Counter[str] = Counter()
        self.requested: deque[tuple[Link, int]] = deque()
        """Messages a command asked for, sent on its link after its ACK."""
        self.unexpected_types: Counter[str] = Counter()
        self.setpoint_log: deque[tuple[float, Setpoint]] = deque(maxlen=2000)
        """The last setpoints received, with their times: what the companion really sent."""
        self.mode_changes: list[tuple[float, str, str]] = []
        """(time, mode, why) for every mode change."""
        self.texts: deque[tuple[float, int, str]] = deque(maxlen=100)
        """(time, severity, text) for every STATUSTEXT sent."""
        self.companion_texts: deque[tuple[float, int, str]] = deque(maxlen=100)
        """(time, severity, text) for every STATUSTEXT another component sent us."""
        self.obstacle_distance: Any = None
        """The last OBSTACLE_DISTANCE a companion sent (PX4's collision prevention input)."""

    def _link(self, sink: Sink, intervals: dict[int, float], now: float) -> Link:
        mav = mavlink.MAVLink(sink, srcSystem=self.config.sysid, srcComponent=1)
        due = {m: now if math.isfinite(i) else math.inf for m, i in intervals.items()}
        return Link(mav, dict(intervals), intervals, due)

    # -- what the outside sees -------------------------------------------------------------

    @property
    def mode_name(self) -> str:
        return MODE_NAMES[self.mode]

    @property
    def on_ground(self) -> bool:
        return bool(self.state.position[2] >= -0.02 and abs(self.state.velocity[2]) < 0.2)

    @property
    def position_valid(self) -> bool:
        """A position estimate exists (no GPS failure now)."""
        return not self._failing("gps", self.time)

    @property
    def rc_present(self) -> bool:
        return self.time - self.sticks_time <= self.params["COM_RC_LOSS_T"]

    @property
    def prearm_ok(self) -> bool:
        return not self._failing("arm", self.time) and self.battery > self.params["BAT_CRIT_THR"]

    @property
    def home(self) -> np.ndarray:
        return np.array([*self.config.start, 0.0])

    @property
    def base_mode(self) -> int:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | BASE_FLAGS.get(self.mode, AUTO_FLAGS)
        return int(base | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0))

    def _failing(self, kind: str, t: float) -> bool:
        return kind in self.injected or (
            kind in self.scheduled
            and any(f.kind == kind and f.active(t) for f in self.config.failures)
        )

    # -- input -----------------------------------------------------------------------------

    def receive(self, datagram: bytes, now: float, link: str = "api") -> None:
        """Handle one UDP datagram from ``link``: every MAVLink packet in it, counting what is
        not usable."""
        self.reply = self.links[link]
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
        if self._forwarded(message):
            return
        target = getattr(message, "target_system", getattr(message, "target", self.config.sysid))
        if target not in (0, self.config.sysid):
            self.counters["not_for_us"] += 1
            return
        handler = {
            "HEARTBEAT": lambda m, t: None,
            "PING": self._ping,
            "COMMAND_LONG": self._command,
            "COMMAND_INT": self._command,
            "SET_POSITION_TARGET_LOCAL_NED": self._setpoint,
            "SET_MODE": self._set_mode_message,
            "MANUAL_CONTROL": self._manual_control,
            "PARAM_REQUEST_LIST": self._param_list,
            "PARAM_REQUEST_READ": self._param_read,
            "PARAM_SET": self._param_set,
            "TIMESYNC": self._timesync,
            "MISSION_REQUEST_LIST": self._mission_list,
            "FILE_TRANSFER_PROTOCOL": self._ftp,
            "OBSTACLE_DISTANCE": self._obstacle_distance,
            "STATUSTEXT": self._relay_text,
        }.get(kind)
        if handler is None:
            self.counters["unexpected"] += 1
            self.unexpected_types[kind] += 1
            return
        handler(message, now)

    def _obstacle_distance(self, m: Any, now: float) -> None:
        """A companion's obstacle map: kept, and sent on to the ground station as PX4 streams
        its ``obstacle_distance`` topic (QGroundControl draws it)."""
        self.obstacle_distance = m
        for link in self._other_links():
            link.mav.obstacle_distance_send(
                m.time_usec,
                m.sensor_type,
                m.distances,
                m.increment,
                m.min_distance,
                m.max_distance,
                m.increment_f,
                m.angle_offset,
                m.frame,
            )

    def _relay_text(self, m: Any, now: float) -> None:
        """Another component's STATUSTEXT, sent on to the other links (never back: the
        companion would hear its own words as the autopilot's)."""
        self.companion_texts.append((now, int(m.severity), m.text))
        for link in self._other_links():
            link.mav.statustext_send(m.severity, m.text.encode()[:50])

    def _forwarded(self, m: Any) -> bool:
        """PX4's MAVLink forwarding between its links, for the companion's component: what a
        ground station addresses to it goes to the other links (``target_component`` 196), and
        its heartbeat and parameters come back (from component 196). Sent as they came."""
        to_companion = getattr(m, "target_component", None) == COMPANION_COMPONENT
        from_companion = m.get_srcComponent() == COMPANION_COMPONENT and m.get_type() in (
            "HEARTBEAT",
            "PARAM_VALUE",
        )
        if not (to_companion or from_companion):
            return False
        for link in self._other_links():
            link.mav.file.write(bytes(m.get_msgbuf()))
        self.counters["forwarded"] += 1
        return True

    def _other_links(self) -> list[Link]:
        return [link for link in self.links.values() if link is not self.reply]

    def _ping(self, m: Any, now: float) -> None:
        if m.target_system == 0:  # a request; a reply names its target
            self.reply.mav.ping_send(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent())

    def _timesync(self, m: Any, now: float) -> None:
        """A request (``tc1`` 0) is answered with our time in ``tc1`` and theirs in ``ts1``."""
        if m.tc1 == 0:
            self.reply.mav.timesync_send(int((now - self.boot) * 1e9), m.ts1)

    def _mission_list(self, m: Any, now: float) -> None:
        """No mission on board: MISSION_COUNT 0, of the type asked for."""
        mission_type = getattr(m, "mission_type", 0)
        self.reply.mav.mission_count_send(m.get_srcSystem(), m.get_srcComponent(), 0, mission_type)

    def _ftp(self, m: Any, now: float) -> None:
        """MAVLink FTP is not offered: every request gets a NAK (UnknownCommand) at once."""
        request = bytes(m.payload)
        nak = bytearray(251)
        nak[0:2] = request[0:2]  # the request's sequence number
        nak[2] = request[2]  # session
        nak[3], nak[4], nak[5] = 129, 1, request[3]  # NAK, one data byte, the request's opcode
        nak[12] = 7  # kErrUnknownCommand
        self.reply.mav.file_transfer_protocol_send(0, m.get_srcSystem(), m.get_srcComponent(), nak)

    def _manual_control(self, m: Any, now: float) -> None:
        values = (m.x, m.y, m.z, m.r)
        if not all(-1000 <= v <= 1000 for v in values):
            self.counters["bad_manual_control"] += 1
            return
        self.manual_input(Sticks(m.x / 1000, m.y / 1000, m.z / 500 - 1, m.r / 1000), now)

    def manual_input(self, sticks: Sticks, now: float) -> None:
        """The pilot's sticks (MANUAL_CONTROL's z is 0-1000 with 500 centred, as MAVSDK sends)."""
        if not self._failing("rc", now):
            self.sticks = sticks
            self.sticks_time = now
            self.rc_seen = True

    def _setpoint(self, m: Any, now: float) -> None:
        if m.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            self.counters["unexpected"] += 1
            return
        mask = m.type_mask
        position = None if mask & 0b111 == 0b111 else np.array([m.x, m.y, m.z])
        velocity = None if mask & 0b111000 == 0b111000 else np.array([m.vx, m.vy, m.vz])
        yaw = None if mask & (1 << 10) else float(m.yaw)
        used = [
            *(position if position is not None else ()),
            *(velocity if velocity is not None else ()),
            *((yaw,) if yaw is not None else ()),
        ]
        if not all(math.isfinite(v) for v in used) or (position is None and velocity is None):
            self.counters["bad_setpoint"] += 1
            return
        self.offboard_setpoint(Setpoint(position, velocity, yaw), now)

    def offboard_setpoint(self, setpoint: Setpoint, now: float) -> None:
        """An offboard setpoint (checked finite), as SET_POSITION_TARGET_LOCAL_NED brings it."""
        self.setpoint = setpoint
        self.setpoint_time = now
        self.counters["setpoints"] += 1
        self.setpoint_log.append((now, self.setpoint))

    def _command(self, m: Any, now: float) -> None:
        params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        result = self.command(m.command, params, now)
        self.reply.mav.command_ack_send(
            m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
        )
        self._send_requested(now)  # what a request asked for follows its ACK

    def _send_requested(self, now: float) -> None:
        while self.requested:
            link, message_id = self.requested.popleft()
            self._send(link, message_id, now)

    def command(self, command: int, params: tuple[float, ...], now: float) -> int:
        """Carry out a MAVLink command (COMMAND_LONG or COMMAND_INT); the MAV_RESULT."""
        self.counters["commands"] += 1
        accepted, denied = int(mavlink.MAV_RESULT_ACCEPTED), int(mavlink.MAV_RESULT_DENIED)
        p1, p2, p3, _, _, _, p7 = params
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            wanted = int(p1)
            if wanted in self.reply.intervals or wanted in ON_REQUEST:
                self.requested.append((self.reply, wanted))
                return accepted
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.requested.append((self.reply, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
            return accepted
        if command == 410:  # MAV_CMD_GET_HOME_POSITION, older clients
            self.requested.append((self.reply, mavlink.MAVLINK_MSG_ID_HOME_POSITION))
            return accepted
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return accepted if self._set_interval(int(p1), p2, now) else denied
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return accepted if self._arm(p1 == 1, p2 == 21196, now) else denied
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(p7, now)
        if command == mavlink.MAV_CMD_NAV_LAND:
            return self.request_mode(LAND, now)
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.request_mode(RTL, now)
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            if not int(p1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return int(mavlink.MAV_RESULT_UNSUPPORTED)
            return self.request_mode((int(p2) << 16) | (int(p3) << 24), now)
        if command == mavlink.MAV_CMD_INJECT_FAILURE:
            return self._inject(int(p1), int(p2))
        self.counters["unsupported_command"] += 1
        return int(mavlink.MAV_RESULT_UNSUPPORTED)

    def _set_mode_message(self, m: Any, now: float) -> None:
        """Legacy SET_MODE (MAVROS's ``set_mode``): as DO_SET_MODE, acknowledged as it."""
        result = (
            self.request_mode(m.custom_mode, now)
            if m.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            else int(mavlink.MAV_RESULT_UNSUPPORTED)
        )
        self.reply.mav.command_ack_send(
            mavlink.MAV_CMD_DO_SET_MODE, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
        )

    def _inject(self, unit: int, kind: int) -> int:
        """MAV_CMD_INJECT_FAILURE for GPS and the RC signal, when SYS_FAILURE_EN allows it."""
        if not self.params["SYS_FAILURE_EN"]:
            self._say(mavlink.MAV_SEVERITY_CRITICAL, "Failure injection disabled (SYS_FAILURE_EN)")
            return int(mavlink.MAV_RESULT_DENIED)
        name = {
            mavlink.FAILURE_UNIT_SENSOR_GPS: "gps",
            mavlink.FAILURE_UNIT_SYSTEM_RC_SIGNAL: "rc",
        }.get(unit)
        if name is None or kind not in (mavlink.FAILURE_TYPE_OK, mavlink.FAILURE_TYPE_OFF):
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        if kind == mavlink.FAILURE_TYPE_OFF:
            self.injected.add(name)
        else:
            self.injected.discard(name)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _takeoff(self, altitude_amsl: float, now: float) -> int:
        """NAV_TAKEOFF's param 7 is AMSL; below home + MIS_TAKEOFF_ALT (or NaN) it is raised
        to that (PX4's navigator, ``takeoff.cpp``); the parameter itself is not touched."""
        if not (self.armed and self.on_ground):
            self._say(mavlink.MAV_SEVERITY_CRITICAL, "Takeoff denied: disarmed or in the air")
            return int(mavlink.MAV_RESULT_DENIED)
        minimum = self.params["MIS_TAKEOFF_ALT"]
        above_home = altitude_amsl - self.config.origin_alt_m
        if not math.isfinite(altitude_amsl):
            self._say(mavlink.MAV_SEVERITY_INFO, f"Using minimum takeoff altitude: {minimum:.2f} m")
            above_home = minimum
        elif above_home < minimum:
            if above_home < minimum - 0.1:
                self._say(
                    mavlink.MAV_SEVERITY_CRITICAL,
                    f"Using minimum takeoff altitude: {minimum:.2f} m",
                )
            above_home = minimum
        result = self.request_mode(TAKEOFF, now)
        if result == mavlink.MAV_RESULT_ACCEPTED:
            self.takeoff_altitude_m = above_home
        return result

    def request_mode(self, mode: int, now: float) -> int:
        """A mode change asked for (DO_SET_MODE, SET_MODE, NAV_LAND, ...): the MAV_RESULT. A mode
        that cannot run now (PX4's mode requirements) is refused with a STATUSTEXT."""
        if mode not in MODE_NAMES:
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        why = self._cannot_run(mode, now)
        if why is not None:
            self.counters["mode_refused"] += 1
            if mode == OFFBOARD:
                self.counters["offboard_refused"] += 1
            self._say(
                mavlink.MAV_SEVERITY_CRITICAL,
                f"Switching to {MODE_NAMES[mode]} is currently not possible",
            )
            self._say(mavlink.MAV_SEVERITY_INFO, why)
            return int(mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
        self.pending = None  # a mode chosen by the user ends the failsafe's countdown
        self._set_mode(mode, now, "mode command")
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _cannot_run(self, mode: int, now: float) -> str | None:
        name = MODE_NAMES[mode]
        if any(f.kind == "mode" and f.mode == name and f.active(now) for f in self.config.failures):
            return f"{name}: mode unavailable (injected failure)"
        if mode in STICK_MODES and not self.rc_present:
            return f"{name}: no manual control input"
        if mode in POSITION_MODES and not self.position_valid:
            return f"{name}: no valid position estimate"
        stale = now - self.setpoint_time > self.params["COM_OF_LOSS_T"]
        if mode == OFFBOARD and stale:  # offboardCheck.cpp: a setpoint younger than COM_OF_LOSS_T
            return "OFFBOARD: no offboard signal"
        if mode == TAKEOFF and not (self.armed and self.on_ground):
            return "TAKEOFF: disarmed or in the air"
        if mode in (LAND, RTL) and not self.armed:
            return f"{name}: disarmed"
        return None

    def _set_interval(self, message_id: int, interval_us: float, now: float) -> bool:
        link = self.reply
        if message_id not in link.defaults:
            return False
        if interval_us == 0:
            link.intervals[message_id] = link.defaults[message_id]
        elif interval_us < 0:
            link.intervals[message_id] = math.inf
        else:
            link.intervals[message_id] = interval_us / 1e6
        link.due[message_id] = now + (
            0.0 if math.isfinite(link.intervals[message_id]) else math.inf
        )
        return True

    def _arm(self, arm: bool, force: bool, now: float) -> bool:
        if arm:
            if self.armed:
                return True
            refusal = (
                "Arming denied: vehicle in the air"
                if not self.on_ground and not force
                else None
                if self.prearm_ok or force
                else "Arming denied: pre-arm checks failed"
            )
            if refusal is not None:
                self._say(mavlink.MAV_SEVERITY_CRITICAL, refusal)
                return False
            self.armed = True
            self.hold_point = self.state.position.copy()
            self._say(mavlink.MAV_SEVERITY_INFO, "Armed by external command")
            self._heartbeat()
            for link in self.links.values():
                self._send(link, mavlink.MAVLINK_MSG_ID_HOME_POSITION, now)
            return True
        if not self.on_ground and not force:
            self._say(mavlink.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return False
        self._disarm(now, "Disarmed by external command")
        return True

    def _disarm(self, now: float, why: str) -> None:
        self.armed = False
        position = self.state.position.copy()
        position[2] = 0.0
        self.state = replace(self.state, position=position, velocity=np.zeros(3))
        self.pending = None
        self._set_mode(HOLD, now, why)
        self._say(mavlink.MAV_SEVERITY_INFO, why)
        self._heartbeat()

    # -- parameters ------------------------------------------------------------------------

    def _param_value(self, link: Link, name: str) -> None:
        p = px4_params.PARAMS[name]
        kind = mavlink.MAV_PARAM_TYPE_INT32 if p.integer else mavlink.MAV_PARAM_TYPE_REAL32
        link.mav.param_value_send(
            name.encode(),
            px4_params.to_wire(name, self.params[name]),
            kind,
            len(px4_params.ORDER),
            px4_params.ORDER.index(name),
        )

    def _param_list(self, m: Any, now: float) -> None:
        for name in px4_params.ORDER:
            self._param_value(self.reply, name)

    def _param_read(self, m: Any, now: float) -> None:
        names = px4_params.ORDER
        name = (
            m.param_id
            if m.param_index < 0
            else names[m.param_index]
            if m.param_index < len(names)
            else None
        )
        if name in self.params:
            self._param_value(self.reply, name)
        else:
            self.counters["unknown_param"] += 1

    def _param_set(self, m: Any, now: float) -> None:
        name = m.param_id
        if name not in self.params:
            self.counters["unknown_param"] += 1
            return
        value = px4_params.from_wire(name, m.param_value)
        why = px4_params.check(name, value)
        if why is not None:
            self.counters["bad_param"] += 1
            self._say(mavlink.MAV_SEVERITY_CRITICAL, why[:50])
        else:
            self.params[name] = value
        self._param_value(self.reply, name)  # the value it now has, accepted or not

    # -- time ------------------------------------------------------------------------------

    def _set_mode(self, mode: int, now: float, why: str) -> None:
        if mode != self.mode:
            self.mode = mode
            self.mode_changes.append((now, MODE_NAMES[mode], why))
            self.hold_point = self.state.position.copy()
            self.manual_yaw = self.state.yaw
            self.rtl_phase = "climb" if mode == RTL else ""
            if why != "mode command":
                self._say(mavlink.MAV_SEVERITY_INFO, f"{MODE_NAMES[mode]}: {why}"[:50])
            self._heartbeat()

    def _failsafe(self, condition: str, mode: int, reason: str, now: float) -> None:
        """Act on ``condition`` once: HOLD for COM_FAIL_ACT_T, then ``mode`` (PX4's failsafe
        framework gives the user that long to notice)."""
        if not self._first(condition):
            return
        self.counters[f"failsafe_{condition}"] += 1
        delay = self.params["COM_FAIL_ACT_T"]
        self._say(mavlink.MAV_SEVERITY_CRITICAL, f"Failsafe: {reason}, {MODE_NAMES[mode]}"[:50])
        if delay > 0 and mode != HOLD and self.position_valid:
            self._set_mode(HOLD, now, f"failsafe: {reason}")
            self.pending = PendingFailsafe(mode, reason, now + delay)
        else:
            self._set_mode(mode, now, f"failsafe: {reason}")

    def _first(self, condition: str) -> bool:
        """True the first time ``condition`` is seen since it last cleared (it then latches)."""
        if condition in self.latched:
            return False
        self.latched.add(condition)
        return True

    def _clear(self, condition: str) -> None:
        self.latched.discard(condition)

    def _watch(self, t: float) -> None:
        """The failsafe checks of one physics step (commander's, simplified)."""
        if self.pending is not None and t >= self.pending.due:
            pending, self.pending = self.pending, None
            self._set_mode(pending.mode, t, f"failsafe: {pending.reason}")
        if self.mode == OFFBOARD and t - self.setpoint_time > self.params["COM_OF_LOSS_T"]:
            self.counters["offboard_lost"] += 1
            action = int(self.params["COM_OBL_RC_ACT"])
            fallback = {0: POSCTL, 1: ALTCTL, 2: MANUAL, 3: RTL, 4: LAND}.get(action, HOLD)
            if fallback in STICK_MODES and not self.rc_present:
                fallback = HOLD
            self._set_mode(fallback, t, "offboard setpoints lost (COM_OF_LOSS_T)")
        self._watch_position(t)
        if not self.armed:
            return
        self._watch_rc(t)
        self._watch_battery(t)
        self._watch_geofence(t)

    def _watch_position(self, t: float) -> None:
        if self.position_valid:
            self.position_lost_since = None
            return
        if self.position_lost_since is None:
            self.position_lost_since = t
            self._say(mavlink.MAV_SEVERITY_CRITICAL, "Position estimate lost (GPS)")
        late = t - self.position_lost_since >= self.params["COM_POS_FS_DELAY"]
        if late and self.armed and self.mode in POSITION_MODES:
            fallback = ALTCTL if self.mode == POSCTL and self.rc_present else LAND
            self.pending = None
            self._say(mavlink.MAV_SEVERITY_CRITICAL, "Failsafe: no position, descending")
            self._set_mode(fallback, t, "failsafe: position lost")

    def _watch_rc(self, t: float) -> None:
        if not self.rc_seen or self.rc_present:
            self._clear("rc")
            return
        exempt = int(self.params["COM_RCL_EXCEPT"])
        excepted = (self.mode == HOLD and exempt & 2) or (self.mode == OFFBOARD and exempt & 4)
        action = FAILSAFE_ACTIONS.get(int(self.params["NAV_RCL_ACT"]))
        if action is not None and not excepted and not self.on_ground:
            self._failsafe("rc", action, "manual control lost", t)

    def _watch_battery(self, t: float) -> None:
        act = int(self.params["COM_LOW_BAT_ACT"])
        if self.battery < self.params["BAT_EMERGEN_THR"] and act in (2, 3):
            self._failsafe("battery_emergency", LAND, "battery emergency", t)
        elif self.battery < self.params["BAT_CRIT_THR"]:
            if act in (2, 3):
                self._failsafe("battery_critical", LAND if act == 2 else RTL, "battery critical", t)
            elif self._first("battery_critical"):
                self._say(mavlink.MAV_SEVERITY_CRITICAL, "Critical battery level!")
        elif self.battery < self.params["BAT_LOW_THR"] and self._first("battery_low"):
            self._say(mavlink.MAV_SEVERITY_WARNING, "Low battery level")

    def _watch_geofence(self, t: float) -> None:
        north, east, down = self.state.position.tolist()  # home is on the ground: down 0
        home_north, home_east = self.config.start[:2]
        horizontal, vertical = self.params["GF_MAX_HOR_DIST"], self.params["GF_MAX_VER_DIST"]
        dn, de = north - home_north, east - home_east
        outside = (  # squared, well inside, first: numpy's hypot of two floats costs a microsecond
            horizontal > 0
            and dn * dn + de * de > (0.999 * horizontal) ** 2
            and float(np.hypot(dn, de)) > horizontal
        ) or (vertical > 0 and -down > vertical)
        if not outside:
            self._clear("geofence")
            return
        if not self._first("geofence"):
            return
        action = {2: HOLD, 3: RTL, 5: LAND}.get(int(self.params["GF_ACTION"]))
        if action is None:
            if self.params["GF_ACTION"] == 1:
                self._say(mavlink.MAV_SEVERITY_CRITICAL, "Geofence exceeded")
            return
        self.counters["failsafe_geofence"] += 1
        self._say(mavlink.MAV_SEVERITY_CRITICAL, f"Geofence exceeded: {MODE_NAMES[action]}")
        self._set_mode(action, t, "failsafe: geofence")

    def _target(self, now: float) -> Setpoint:
        """What the vehicle follows in the current mode."""
        position = self.state.position
        if not self.position_valid and self.mode != OFFBOARD:
            return self._blind()
        if self.mode == OFFBOARD and self.setpoint is not None:
            return self.setpoint  # dead-reckoned until COM_POS_FS_DELAY ends it
        if self.mode == TAKEOFF:
            goal = self.hold_point.copy()
            goal[2] = -self.takeoff_altitude_m
            if abs(position[2] - goal[2]) < 0.1:
                self._set_mode(HOLD, now, "takeoff altitude reached")
            return Setpoint(position=goal)
        if self.mode == LAND:
            return Setpoint(
                position=np.array([*self.hold_point[:2], 0.0]),
                velocity=np.array([0.0, 0.0, self.params["MPC_LAND_SPEED"]]),
            )
        if self.mode == RTL:
            return self._rtl(now)
        if self.mode in STICK_MODES:
            return self._manual(now)
        return Setpoint(position=self.hold_point)

    def _blind(self) -> Setpoint:
        """No position: level out and descend (PX4's Descend), or fly the sticks' climb rate."""
        down = self.params["MPC_LAND_SPEED"] if self.mode == LAND else self._climb()
        return Setpoint(velocity=np.array([0.0, 0.0, down]))

    def _climb(self) -> float:
        """The throttle stick's vertical speed, down positive (0 centred)."""
        throttle = self.sticks.throttle if abs(self.sticks.throttle) >= STICK_DEADZONE else 0.0
        limit = self.params["MPC_Z_VEL_MAX_UP" if throttle > 0 else "MPC_Z_VEL_MAX_DN"]
        return -throttle * limit

    def _manual(self, now: float) -> Setpoint:
        """POSCTL: sticks command velocity in the heading's frame; centred sticks brake, then
        hold the position; ALTCTL and MANUAL: the same without the position lock (no wind)."""
        s, dt = self.sticks, self.config.physics_dt_s
        self.manual_yaw = math.remainder(
            self.manual_yaw + s.yaw * self.config.limits.max_yaw_rate_rps * dt, math.tau
        )
        speed = min(self.params["MPC_VEL_MANUAL"], self.config.limits.max_speed_mps)
        c, n = math.cos(self.state.yaw), math.sin(self.state.yaw)
        forward, right = s.pitch * speed, s.roll * speed
        velocity = np.array([forward * c - right * n, forward * n + right * c, self._climb()])
        horizontal_centred = max(abs(s.pitch), abs(s.roll)) < STICK_DEADZONE
        moving = float(np.hypot(*self.state.velocity[:2])) > BRAKED_MPS
        if not horizontal_centred or moving or self.mode != POSCTL:
            self.hold_point = self.state.position.copy()  # locked once braked
            return Setpoint(velocity=velocity, yaw=self.manual_yaw)
        if abs(s.throttle) >= STICK_DEADZONE:
            self.hold_point[2] = self.state.position[2]
            return Setpoint(velocity=velocity, yaw=self.manual_yaw)
        return Setpoint(position=self.hold_point, yaw=self.manual_yaw)

    def _rtl(self, now: float) -> Setpoint:
        position = self.state.position
        home = self.home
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
        if self.requested:
            self._send_requested(now)
        dt = self.config.physics_dt_s
        while self.time + dt <= now:
            self.time += dt
            self._physics(self.time)
        if not self.config.streams:
            return
        for link in self.links.values():
            for message_id, interval in link.intervals.items():
                if now >= link.due[message_id]:
                    self._send(link, message_id, now)
                    link.due[message_id] = max(link.due[message_id] + interval, now)

    def _physics(self, t: float) -> None:
        if self.config.rc and t - self.sticks_time >= RC_PERIOD_S:
            self.manual_input(Sticks(), t)  # the simulated radio, sticks centred
        self._battery(t)
        self._watch(t)
        if not self.armed:
            return
        self.state = step(self.state, self._target(t), self.config.limits, self.config.physics_dt_s)
        on_ground = self.on_ground
        if on_ground and self.mode == LAND:
            self.landed_since = self.landed_since if self.landed_since is not None else t
            if t - self.landed_since >= self.params["COM_DISARM_LAND"] >= 0:
                self._disarm(t, "Landed: auto-disarmed")
        else:
            self.landed_since = t if on_ground else None

    def _battery(self, t: float) -> None:
        """SITL's battery: drains over SIM_BAT_DRAIN while armed, to SIM_BAT_MIN_PCT; a battery
        failure sets the level it reads from then on."""
        for i, f in self.battery_failures:
            if f.start <= t and i not in self.battery_failed:
                self.battery_failed.add(i)
                self.battery = self.battery_floor = min(self.battery, f.level)
        if self.armed:
            floor = min(self.battery_floor, self.params["SIM_BAT_MIN_PCT"] / 100)
            drained = self.battery - self.config.physics_dt_s / self.params["SIM_BAT_DRAIN"]
            self.battery = max(floor, drained) if self.battery > floor else self.battery

    # -- output ----------------------------------------------------------------------------

    def _say(self, severity: int, text: str) -> None:
        """STATUSTEXT on every link (PX4's mavlink_log_*), kept in :attr:`texts`."""
        self.texts.append((self.time, int(severity), text))
        for link in self.links.values():
            link.mav.statustext_send(severity, text.encode()[:50])

    def send_sensor(self, message: Any) -> None:
        """A range sensor's message on the API link, as PX4 streams its own sensors to the
        companion (``sim/autopilot_sensor.py``)."""
        self.links["api"].mav.send(message)

    def _heartbeat(self) -> None:
        for link in self.links.values():
            self._send(link, mavlink.MAVLINK_MSG_ID_HEARTBEAT, self.time)

    @property
    def system_status(self) -> int:
        if not self.armed:
            return int(mavlink.MAV_STATE_STANDBY)
        if self.latched - {"battery_low"} or self.position_lost_since is not None:
            return int(mavlink.MAV_STATE_CRITICAL)
        return int(mavlink.MAV_STATE_ACTIVE)

    def geodetic(self, north: float, east: float) -> tuple[int, int]:
        """Latitude and longitude [1e-7 deg] of a local point (flat earth about the origin)."""
        lat0 = math.radians(self.config.origin_lat_deg)
        lat = self.config.origin_lat_deg + math.degrees(north / EARTH_RADIUS_M)
        lon = self.config.origin_lon_deg + math.degrees(east / (EARTH_RADIUS_M * math.cos(lat0)))
        return round(lat * 1e7), round(lon * 1e7)

    def _send(self, link: Link, message_id: int, now: float) -> None:
        send_message(self, link.mav, message_id, now)

    @property
    def landed_state(self) -> int:
        if self.on_ground:
            return int(mavlink.MAV_LANDED_STATE_ON_GROUND)
        if self.mode == TAKEOFF:
            return int(mavlink.MAV_LANDED_STATE_TAKEOFF)
        if self.mode == LAND:
            return int(mavlink.MAV_LANDED_STATE_LANDING)
        return int(mavlink.MAV_LANDED_STATE_IN_AIR)
