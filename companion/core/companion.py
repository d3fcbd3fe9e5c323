"""The companion core: the whole companion as one pure object that every clock drives.

Built from the configuration by its constructor, the one construction path for the daemon and
lockstep alike. One :meth:`Companion.step` per control tick takes everything that arrived since
the last one (obstacle reports and commands with their arrival times, telemetry, sources that
went away, the results of vehicle actions) and ``now``, and returns everything to do: the
setpoint, vehicle actions (arm, take off, offboard, hold, land), what to publish, and the
flight-log record. Inside: the mission state machine, command handling, the offboard warm-up,
perception (ingest and tracker, with the vehicle's pose history for body-frame reports), the
rolling grid, the navigator and the governor. No clock reads, no I/O, no asyncio: every time is
``now`` or an arrival time on the caller's one clock, so the same inputs give the same outputs.
"""

from __future__ import annotations

import bisect
import math
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property, partial
from typing import Any

import numpy as np

from companion.core.cadence import Cadence
from companion.core.command import Command, is_goal, parse, preempts
from companion.core.config import CoreConfig
from companion.core.fleet import Fleet, neighbourhood
from companion.core.ingest import Ingest, Pose
from companion.core.mission import OFFBOARD_MODES, Action, Inputs, Mission, Mode, step
from companion.core.perception import Perception, Received
from companion.core.pipeline import Pipeline, Tick
from companion.core.record import TickRecord, millimetre_rows, millimetres, tick_record
from companion.core.scene import Scene, Window
from companion.core.tracker import Tracker
from companion.core.tunables import tuned, values
from companion.core.types import Setpoint, Telemetry, Tracks, Vector3
from companion.core.wire import ObstacleReport
from companion.errors import ConfigError

POSE_HISTORY = 400
"""Telemetry poses kept for body-frame reports (20 s at 20 Hz)."""
POSE_SLACK_S = 0.05
"""A report stamped this far past the newest pose still takes that pose."""
ACKS_KEPT = 10
STALL_MEMORY_S = 3.0
"""An OFFBOARD loss this soon after the companion's own stall is blamed on the stall (PX4
notices a silent offboard stream after ``COM_OF_LOSS_T``, 1 s by default)."""
NOTICE_MEMORY_S = 3.0
"""An OFFBOARD loss this soon after an autopilot warning is the autopilot's failsafe."""
PILOT_MODES = {"MANUAL", "ALTCTL", "POSCTL", "STABILIZED", "ACRO"}
"""Modes flown by the pilot's sticks: leaving OFFBOARD for one is the pilot's doing."""
RETRY_S = {Action.ARM: 5.0, Action.START_OFFBOARD: 1.0}
"""After the autopilot refuses, ask again no sooner than this [s]."""
NO_TRACKS = Tracks.none(0.0)
"""What a tick that made no plan saw, made once (18 us a tick before take-off); its record
reads no stamp."""


@dataclass(frozen=True)
class Arrival:
    """A message as it arrived: its key below the vehicle's topic (``lidar`` for a report,
    ``gcs/land`` for a command), its bytes, when (the core's clock)."""

    name: str
    payload: bytes
    at_s: float
    key: str = ""
    """The full key, for a ROS 2 message (its type and hash are in it)."""
    attachment: bytes | None = None


@dataclass(frozen=True)
class VehicleAction:
    """Something the shell must ask of the autopilot; its result comes back as
    :class:`ActionResult`."""

    action: Action
    altitude_m: float | None = None
    """For a take-off: the altitude above home [m]."""


@dataclass(frozen=True)
class ActionResult:
    action: Action
    ok: bool
    detail: str = ""


@dataclass(frozen=True)
class TickInputs:
    """Everything that arrived since the last tick."""

    telemetry: Telemetry
    reports: Sequence[Arrival] = ()
    commands: Sequence[Arrival] = ()
    sources_lost: Sequence[str] = ()
    results: Sequence[ActionResult] = ()
    parameters: Sequence[tuple[str, float]] = ()
    """Tunables a ground station set (MAVLink parameters: ``companion/core/tunables.py``)."""
    fleet: Sequence[Arrival] = ()
    """Neighbours' state messages (``companion/core/fleet.py``), by their full keys."""
    fleet_lost: Sequence[str] = ()
    """Neighbours whose liveliness ended."""
    fleet_isolated: bool = False
    """No router to hear the fleet through (a Zenoh client connected to none)."""


OUTPUT_VERSION = 1
"""Version of the JSON outputs' schemas (docs/wire.md); raised when a field changes meaning."""


def output_schema(topic: str) -> str:
    """The schema name an output carries, in its body and in its Zenoh encoding."""
    return f"companion.{topic}/{OUTPUT_VERSION}"


@dataclass(frozen=True)
class Publication:
    """A message for the network: the last part of its key and what builds its JSON body (which
    names its schema, :func:`output_schema`) from the tick's values. The body is built when a
    shell reads it: lockstep sends none, and the tracks' body was 8 % of its flights."""

    topic: str
    make: Callable[[], dict[str, Any]]
    key: str | None = None
    """The full key, for a message not under the vehicle's own keys (the fleet's cells)."""

    @cached_property
    def body(self) -> dict[str, Any]:
        return self.make()

    @property
    def schema(self) -> str:
        return output_schema(self.topic)


def tracks_message(now: float, tracks: Tracks) -> dict[str, Any]:
    """The fused tracks predicted to ``now``, with their position covariance (local NED)."""
    spread = tracks.covariance[:, :2, :2].reshape(-1, 4)
    rows = millimetre_rows(np.column_stack((tracks.position, tracks.velocity, spread)))
    return {
        "schema": output_schema("tracks"),
        "stamp_s": round(now, 3),
        "frame": "local_ned",
        "tracks": [
            {
                "id": t.id,
                "position_m": row[0:2],
                "velocity_mps": row[2:4],
                "covariance_m2": [row[4:6], row[6:8]],
                "size_m": t.size_m,
                "shape": t.shape,
                "confirmed": t.confirmed,
                "sources": list(t.sources),
            }
            for t, row in zip(tracks.estimates(), rows, strict=True)
        ],
    }


def state_message(
    now: float,
    vehicle: str,
    mission: Mission,
    tel: Telemetry,
    setpoint: Setpoint | None,
    goal: tuple[float, float] | None,
    local_goal: tuple[float, float] | None,
) -> dict[str, Any]:
    """Where the vehicle is and what the companion does with it, stamped (local NED)."""
    return {
        "schema": output_schema("state"),
        "stamp_s": round(now, 3),
        "frame": "local_ned",
        "vehicle": vehicle,
        "state": mission.mode.value,
        "reason": mission.reason,
        "position_m": millimetres(tel.position) if tel.has_position else None,
        "velocity_mps": millimetres(tel.velocity) if tel.has_position else None,
        "yaw_rad": round(tel.yaw, 4),
        "setpoint": None
        if setpoint is None
        else {
            "position_m": millimetres(setpoint.position),
            "velocity_mps": millimetres(setpoint.velocity),
            "yaw_rad": round(setpoint.yaw, 4),
        },
        "goal": goal,
        "local_goal": local_goal,
    }


@dataclass(frozen=True)
class TickOutputs:
    setpoint: Setpoint | None
    """What to stream this tick; None when the companion is not flying the vehicle."""
    actions: tuple[VehicleAction, ...] = ()
    publish: tuple[Publication, ...] = ()
    record: TickRecord | None = None
    """The flight-log record (``tick_ms`` 0: the shell times the tick), when recording."""
    changes: tuple[str, ...] = ()
    """A line for each change of mission state, for a person."""
    acks: tuple[dict[str, Any], ...] = ()
    """This tick's command acknowledgements (who sent what, accepted or why not)."""
    scene: Scene | None = None
    """What the tick saw and planned, for a view or a log, when the shell asked for scenes."""


@dataclass
class PoseHistory:
    """Recent telemetry poses, to place a body-frame report where the vehicle was at its stamp."""

    stamps: deque[float] = field(default_factory=lambda: deque(maxlen=POSE_HISTORY))
    poses: deque[Pose] = field(default_factory=lambda: deque(maxlen=POSE_HISTORY))

    def add(self, t: Telemetry) -> None:
        if not t.has_position or (self.stamps and t.stamp_s <= self.stamps[-1]):
            return
        self.stamps.append(t.stamp_s)
        self.poses.append((float(t.position[0]), float(t.position[1]), t.yaw))

    def at(self, stamp: float) -> Pose | None:
        """Interpolated linearly between the two poses around ``stamp``; None outside."""
        if not self.stamps or not self.stamps[0] <= stamp <= self.stamps[-1] + POSE_SLACK_S:
            return None
        i = bisect.bisect_left(self.stamps, stamp)
        if i >= len(self.stamps):
            return self.poses[-1]
        if self.stamps[i] == stamp or i == 0:
            return self.poses[i]
        t0, t1 = self.stamps[i - 1], self.stamps[i]
        (n0, e0, y0), (n1, e1, y1) = self.poses[i - 1], self.poses[i]
        w = (stamp - t0) / (t1 - t0)
        turn = math.remainder(y1 - y0, math.tau)
        return (n0 + w * (n1 - n0), e0 + w * (e1 - e0), y0 + w * turn)


def _horizontal(t: Telemetry) -> tuple[float, float]:
    return (float(t.position[0]), float(t.position[1]))


class Companion:
    """One vehicle's companion, stepped once per control tick."""

    def __init__(self, config: CoreConfig, record_epoch_s: float | None = None) -> None:
        """``record_epoch_s``: make a flight-log record every tick, its times from this moment
        (the world's clock start, on the core's clock); None makes none."""
        c = self.config = config
        self.record_epoch_s = record_epoch_s
        self.poses = PoseHistory()
        self.perception = Perception(Ingest(c.ingest, self.poses.at, c.ros), Tracker(c.tracker))
        self.pipeline = Pipeline.build(
            c.grid,
            c.navigator,
            c.governor,
            c.staleness,
            c.vehicle.radius_m,
            c.vehicle.altitude_m,
            c.control.rate_hz,
            c.geofence.fence(),
            c.planner,
        )
        self.fleet = Fleet(c.fleet, c.vehicle.id, c.vehicle.prefix) if c.fleet.enabled else None
        self.mission = Mission(auto_arm=c.vehicle.auto_arm, altitude_m=c.vehicle.altitude_m)
        self.telemetry = Telemetry.unknown()
        self.goal: tuple[float, float] | None = c.mission.goal
        self.goal_reached = False
        self.pending: str | None = None
        """The one mission command waiting for the next mission step."""
        self.acks: deque[dict[str, Any]] = deque(maxlen=ACKS_KEPT)
        self.counters: Counter[str] = Counter()
        self.last_data_stamp = -math.inf
        self.offboard_since: float | None = None
        self.in_flight: set[Action] = set()
        """Actions asked of the autopilot whose result has not come back."""
        self.refused_at: dict[Action, float] = {}
        """When the autopilot last refused each action."""
        self.brake_at: Vector3 | None = None
        """Where the companion stopped flying the vehicle itself: braked to until the autopilot
        confirms the mode it was asked for (MAVSDK would re-send the last plan setpoint)."""
        self.notice_stamp = -math.inf
        self.local_goal: tuple[float, float] | None = None
        self.reasons: tuple[str, ...] = ()
        self.status_cadence = Cadence(c.control.status_period_s)
        self.state_cadence = Cadence(c.control.state_period_s)
        self.last_step = math.inf
        self.stalled_at = -math.inf
        """When the last gap between two steps longer than ``control.stall_s`` ended."""
        self.tick_tracks = NO_TRACKS
        """The tracks this tick's plan saw (for its record)."""
        self.scenes = False
        """Whether each tick's outputs carry its :class:`Scene` (a view or a log is open)."""

    # -- one tick ---------------------------------------------------------------------------

    def step(self, inputs: TickInputs, now: float) -> TickOutputs:
        """Take what arrived, advance the mission, and decide this tick's setpoint."""
        if now - self.last_step > self.config.control.stall_s:
            self.stalled_at = now
            self.counters["stalls"] += 1
        self.last_step = now
        self.telemetry = inputs.telemetry
        self.poses.add(inputs.telemetry)
        for result in inputs.results:
            self._result(result, now)
        for source in inputs.sources_lost:
            self.perception.drop_source(source)
            self.counters["sources_dropped"] += 1
        self._take_reports(inputs.reports, now)
        if self.fleet is not None:
            for arrival in inputs.fleet:
                self.fleet.take(arrival.key, arrival.payload, arrival.at_s)
            for vehicle in inputs.fleet_lost:
                self.fleet.lost(vehicle)
            self.fleet.isolated = inputs.fleet_isolated
        acks = self._commands(inputs.commands, now) + tuple(
            self._tune(name, value) for name, value in inputs.parameters
        )
        before = self.mission
        self.mission, transitions = step(self.mission, self._mission_inputs(now))
        actions = self._actions(transitions, now)
        tick = self._navigate(now)
        setpoint = tick.setpoint if tick is not None else None
        if setpoint is not None:
            actions += self._offboard_request(now)
        else:
            setpoint = self._brake(before.mode)
        changes: tuple[str, ...] = ()
        if inputs.telemetry.notice_stamp_s > self.notice_stamp:
            self.notice_stamp = inputs.telemetry.notice_stamp_s
            changes += (f"autopilot says: {inputs.telemetry.notice}",)
        if self.mission.mode != before.mode:
            changes += (f"state {before.mode} -> {self.mission.mode}: {self.mission.reason}",)
        return TickOutputs(
            setpoint,
            tuple(actions),
            self._publications(now, setpoint, tick),
            self._record(now, tick, setpoint),
            changes,
            acks,
            self._scene(now, tick, setpoint) if self.scenes else None,
        )

    def _take_reports(self, reports: Sequence[Arrival], now: float) -> None:
        if not reports:
            return
        verdicts = self.perception.take(
            [Received(r.name, r.payload, r.at_s, r.key, r.attachment) for r in reports], now
        )
        for v in verdicts:
            if isinstance(v, ObstacleReport):
                self.last_data_stamp = max(self.last_data_stamp, v.stamp_s)

    def _commands(self, arrivals: Sequence[Arrival], now: float) -> tuple[dict[str, Any], ...]:
        """Judge a tick's commands; of its goals only the latest (the others are superseded)."""
        last = max((i for i, a in enumerate(arrivals) if is_goal(a.name)), default=-1)
        acks = []
        for i, arrival in enumerate(arrivals):
            if is_goal(arrival.name) and i != last:
                self.counters["goals_superseded"] += 1
                continue
            acks.append(self._command(arrival, now))
        self.acks.extend(acks)
        return tuple(acks)

    def _command(self, arrival: Arrival, now: float) -> dict[str, Any]:
        """Judge one command (:mod:`companion.core.command`); an accepted one becomes the
        pending command unless a weightier one waits. Returns its acknowledgement."""
        verdict = parse(arrival.name, arrival.payload, self.config.command.commanders)
        if isinstance(verdict, str):
            return self._refuse({"command": arrival.name[-80:], "at": arrival.at_s}, verdict)
        ack: dict[str, Any] = {"command": verdict.name, "by": verdict.by, "at": arrival.at_s}
        if verdict.goal is not None:
            why = self._unreachable(verdict, now)
            if why:
                return self._refuse(ack, why)
            self.goal = verdict.goal
            self.goal_reached = False
        if preempts(verdict.name, self.pending):
            self.pending = verdict.name
        return ack | {"accepted": True}

    def _unreachable(self, command: Command, now: float) -> str | None:
        """Why a goal cannot be flown to: outside the geofence, or inside a known obstacle."""
        assert command.goal is not None
        north, east = command.goal
        if not self.config.geofence.fence().contains(north, east):
            return f"goal {[north, east]} is outside the geofence"
        grid = self.pipeline.grid
        cell = grid.to_cell(north, east)
        if grid.inside(cell):
            occupied = grid.occupancy(grid.footprints(self.perception.tracker.predicted(now)), now)
            if occupied[cell[1], cell[0]]:
                return f"goal {[north, east]} is inside an obstacle (with the vehicle's margin)"
        return None

    def _tune(self, name: str, value: float) -> dict[str, Any]:
        """A parameter set from the ground station: in force at once if the config's rules take
        it; the acknowledgement carries the value in force either way (``parameter``)."""
        ack: dict[str, Any] = {"command": f"set {name[:16]}", "by": "mavlink"}
        try:
            config = tuned(self.config, name, value)
        except ConfigError as exc:
            return self._refuse(ack, str(exc)) | {"parameter": self._in_force(name)}
        self.config = config
        self.pipeline.navigator.config = config.navigator
        self.pipeline.governor = config.governor
        return ack | {"accepted": True, "parameter": self._in_force(name)}

    def _in_force(self, name: str) -> tuple[str, float] | None:
        """``(name, value)`` of a tunable now (None: not a tunable)."""
        now = values(self.config)
        return (name, now[name]) if name in now else None

    def _refuse(self, ack: dict[str, Any], why: str) -> dict[str, Any]:
        self.counters["commands_rejected"] += 1
        return ack | {"accepted": False, "why": why}

    def _result(self, result: ActionResult, now: float) -> None:
        self.in_flight.discard(result.action)
        if result.ok:
            self.counters[f"action_{result.action.value}"] += 1
        else:
            self.counters["action_failed"] += 1
            self.refused_at[result.action] = now

    def _brake(self, before: Mode) -> Setpoint | None:
        """A brake where the companion stopped flying: once on leaving its offboard states (the
        setpoint MAVSDK goes on re-sending is then a brake, not the last plan, whatever mode the
        autopilot is in), and every tick while the autopilot still reports OFFBOARD (until the
        HOLD asked for is confirmed, or the autopilot's failsafe takes over)."""
        tel = self.telemetry
        leaving = before in OFFBOARD_MODES and self.mission.mode not in OFFBOARD_MODES
        if leaving:
            self.brake_at = tel.position.copy() if tel.has_position else None
        if (
            self.brake_at is None
            or not tel.connected
            or not (leaving or tel.flight_mode == "OFFBOARD")
        ):
            self.brake_at = None
            return None
        return Setpoint.brake(self.brake_at, tel.yaw)

    def _mission_inputs(self, now: float) -> Inputs:
        tel = self.telemetry
        return Inputs(
            connected=tel.connected,
            healthy=tel.healthy,
            armed=tel.armed,
            in_air=tel.in_air,
            offboard=tel.flight_mode == "OFFBOARD",
            altitude_m=tel.altitude_m,
            goal_set=self.goal is not None,
            goal_reached=self.goal_reached,
            data_lost=now - self.last_data_stamp > self.config.staleness.hold_after_s,
            command=self._take_pending(),
            stalled=now - self.stalled_at <= STALL_MEMORY_S,
            position_lost=now - tel.stamp_s > self.config.staleness.position_timeout_s,
            failsafe=now - tel.notice_stamp_s <= NOTICE_MEMORY_S
            and tel.flight_mode not in PILOT_MODES,
            arm_refused=now - self.refused_at.get(Action.ARM, -math.inf) < RETRY_S[Action.ARM],
        )

    def _take_pending(self) -> str | None:
        pending, self.pending = self.pending, None
        return pending

    def _actions(self, transitions: list[Action], now: float) -> list[VehicleAction]:
        out = []
        for action in transitions:
            if action == Action.START_OFFBOARD:
                self.offboard_since = now  # stream first; the request follows the warm-up
                continue
            altitude = self.config.vehicle.altitude_m if action == Action.TAKEOFF else None
            out.append(VehicleAction(action, altitude))
            self.in_flight.add(action)
        return out

    def _offboard_request(self, now: float) -> list[VehicleAction]:
        """OFFBOARD is asked for once setpoints have streamed for the warm-up, one at a time."""
        if self.offboard_since is None:
            return []
        if self.telemetry.flight_mode == "OFFBOARD":
            self.offboard_since = None
            return []
        warm = now - self.offboard_since >= self.config.control.offboard_warmup_s
        refused = self.refused_at.get(Action.START_OFFBOARD, -math.inf)
        if not warm or self.in_flight or now - refused < RETRY_S[Action.START_OFFBOARD]:
            return []
        self.in_flight.add(Action.START_OFFBOARD)
        return [VehicleAction(Action.START_OFFBOARD)]

    def _navigate(self, now: float) -> Tick | None:
        """The pipeline's tick while the companion flies the vehicle; None otherwise (and a
        pending OFFBOARD request is dropped: the mission has left the offboard states)."""
        if self.mission.mode not in OFFBOARD_MODES:
            self.offboard_since = None
            return None
        if not self.telemetry.has_position:
            return None
        goal = self.goal if self.mission.mode == Mode.NAVIGATING else None
        if self.fleet is not None and self.fleet.holding:
            goal = None  # until a router is back: flying on among stale discs is the option
        self.tick_tracks = self.perception.tracker.predicted(now)
        if self.fleet is not None:
            reach = self.config.grid.size_m / math.sqrt(2)  # the window's corners
            neighbours = self.fleet.tracks(now, _horizontal(self.telemetry), reach)
            self.tick_tracks = self.tick_tracks.joined(Tracks.of(neighbours, now))
        result = self.pipeline.tick(
            self.telemetry.state,
            self.tick_tracks,
            self.perception.drain_evidence(),
            goal,
            now - self.last_data_stamp,
            now,
            following=self.telemetry.flight_mode == "OFFBOARD",
        )
        self.reasons = result.reasons
        if self.fleet is not None and self.fleet.isolated:
            self.reasons += ("fleet_isolated",)
        if result.decision is not None:
            self.local_goal = result.decision.local_goal
            self.goal_reached = result.decision.reached
            if result.decision.virtual:
                self.counters["escapes"] += 1
        return result

    # -- what goes out ----------------------------------------------------------------------

    def _scene(self, now: float, tick: Tick | None, sent: Setpoint | None) -> Scene:
        tel = self.telemetry
        decision = tick.decision if tick is not None else None
        grid = self.pipeline.grid
        window = (
            Window(
                tick.origin,
                grid.resolution,
                tick.occupancy,
                decision.potential if decision is not None else None,
                grid.virtual(now),
            )
            if tick is not None
            else None
        )
        return Scene(
            now,
            self.mission.mode.value,
            millimetres(tel.position) if tel.has_position else None,
            tel.yaw,
            self.config.vehicle.radius_m,
            sent,
            self.goal,
            decision.local_goal if decision is not None else None,
            decision.path if decision is not None else (),
            decision.carrot if decision is not None else None,
            self.tracks(now, tick),
            tick.reasons if tick is not None else (),
            window,
        )

    def tracks(self, now: float, tick: Tick | None = None) -> Tracks:
        """The tracks predicted to ``now``: those this tick's plan saw, if it made one."""
        return self.tick_tracks if tick is not None else self.perception.tracker.predicted(now)

    def status(self, now: float) -> dict[str, Any]:
        """The companion's state for a person or a ground station (JSON-ready)."""
        tel = self.telemetry
        return {
            "schema": output_schema("status"),
            "vehicle": self.config.vehicle.id,
            "state": self.mission.mode.value,
            "reason": self.mission.reason,
            "reasons": list(self.reasons),
            "goal": self.goal,
            "local_goal": self.local_goal,
            "position": millimetres(tel.position) if tel.has_position else None,
            "flight_mode": tel.flight_mode,
            "battery": round(tel.battery, 3) if math.isfinite(tel.battery) else None,
            "autopilot_says": tel.notice or None,
            "obstacle_data_age_s": round(now - self.last_data_stamp, 3)
            if math.isfinite(self.last_data_stamp)
            else None,
            "counters": dict(self.counters),
            "perception": self.perception.status(now),
            "commands": list(self.acks)[-5:],
        } | ({"fleet": self.fleet.status(now)} if self.fleet is not None else {})

    def subscriptions(self) -> list[str]:
        """The fleet's key expressions to listen on from where the vehicle is now (the shell
        re-declares them when they change); none without a fleet or a position."""
        tel = self.telemetry
        if self.fleet is None or not tel.has_position:
            return []
        return neighbourhood(self.config.vehicle.prefix, self.fleet.cell(_horizontal(tel)))

    def _publications(
        self, now: float, setpoint: Setpoint | None, tick: Tick | None
    ) -> tuple[Publication, ...]:
        """State and tracks every ``state_period_s``, status every ``status_period_s``."""
        out: tuple[Publication, ...] = ()
        if self.state_cadence.due(now):
            state = partial(
                state_message,
                now,
                self.config.vehicle.id,
                self.mission,
                self.telemetry,
                setpoint,
                self.goal,
                self.local_goal,
            )
            out += (
                Publication("state", state),
                Publication("tracks", partial(tracks_message, now, self.tracks(now, tick))),
            )
        if self.status_cadence.due(now):
            status = self.status(now)
            out += (Publication("status", lambda: status),)
        tel = self.telemetry
        if self.fleet is not None and tel.has_position and self.fleet.due(now):
            decision = tick.decision if tick is not None else None
            path = decision.path if decision is not None else ()
            speed = float(np.hypot(*setpoint.velocity[:2])) if setpoint is not None else 0.0
            key, body = self.fleet.message(
                _horizontal(tel),
                (float(tel.velocity[0]), float(tel.velocity[1])),
                self.config.vehicle.radius_m,
                self.mission.mode.value,
                path,
                speed,
            )
            out += (Publication("fleet_state", lambda: body, key),)  # companion.fleet_state/1
        return out

    def _record(self, now: float, tick: Tick | None, sent: Setpoint | None) -> TickRecord | None:
        if self.record_epoch_s is None:
            return None
        tel = self.telemetry
        tracks = self.tick_tracks if tick is not None else NO_TRACKS
        return tick_record(
            now - self.record_epoch_s,
            self.mission.mode.value,
            self.mission.reason,
            tel.flight_mode,
            tel.position,
            tel.velocity,
            sent,
            tick,
            self.pipeline.grid,
            tracks,
            0.0,
        )
