"""Lockstep: the companion core and the simulator stepped together on a simulated clock.

The same core the daemon runs (``companion.core.companion.Companion``), built from the same
configuration, fed the same kinds of inputs at the same rates: obstacle reports as the sensor's
JSON bytes with their arrival times, telemetry, the results of vehicle actions. The autopilot is
the simulator's own PX4 stub (``sim.autopilot.Autopilot``), asked what MAVSDK would ask of it
(arm, take-off, OFFBOARD, hold, land, setpoints), so a lockstep flight starts on the ground,
disarmed, and goes through arming, take-off and the offboard warm-up like a real one. As fast as
the CPU allows, or paced at ``speed`` times real time. Events (scans, report arrivals, telemetry
samples, ticks, the stall guard's brake) happen at their own times between the 10 ms physics
steps, drawn from a seeded timing profile (``sim/timing.py``). Every tick and every physics step
while armed go to the flight log.
"""

from __future__ import annotations

import gc
import heapq
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from companion.core.companion import (
    ActionResult,
    Arrival,
    Companion,
    TickInputs,
    TickOutputs,
    VehicleAction,
)
from companion.core.mission import OFFBOARD_MODES, Action, Mode
from companion.core.record import TickRecord, timed
from companion.core.scene import Scene
from companion.core.types import Setpoint, Telemetry
from companion.shell.config import CompanionConfig
from companion.shell.flight_log import FlightLog, FlightLogWriter
from sim import autopilot as px4
from sim.app import autopilot_config
from sim.companion_config import companion_config
from sim.recording import truth_records
from sim.scenario import STARTUP_S, Scenario
from sim.sensor import emitter
from sim.timing import PROFILES, Timing
from sim.vehicle import Setpoint as VehicleSetpoint
from sim.vehicle import State as VehicleState
from sim.world import World

PHYSICS_DT_S = 0.01
FLIGHT_MODES = {
    px4.MANUAL: "MANUAL",
    px4.ALTCTL: "ALTCTL",
    px4.OFFBOARD: "OFFBOARD",
    px4.HOLD: "HOLD",
    px4.TAKEOFF: "TAKEOFF",
    px4.LAND: "LAND",
    px4.RTL: "RETURN_TO_LAUNCH",
    px4.POSCTL: "POSCTL",
}
"""PX4's modes by the names MAVSDK's telemetry gives them."""
HOLD_MODE = (4, 3)
"""PX4's main and sub mode for HOLD (AUTO_LOITER), as MAVSDK's ``hold()`` sets it."""
OFFBOARD_MODE = (6, 0)
JUDGED_STEPS = 50
"""Physics steps judged at once: numpy's fixed cost spread over half a simulated second (at
each tick's four or five steps it was 16-38 us a step, at 50 about 8-11; the truth so far lags
the ticks by at most this, a progress line's nearest obstacle by 0.5 s)."""


class _Discard:
    """The stub's MAVLink output, unread: lockstep reads the vehicle's state itself."""

    def write(self, packet: bytes) -> None:
        pass


class AutopilotLink:
    """The stub, asked what MAVSDK asks of a PX4 (``docs/mavsdk4.md``), on the simulated clock."""

    def __init__(self, stub: px4.Autopilot) -> None:
        self.stub = stub
        unknown = Telemetry.unknown()
        self.fix = (unknown.position, unknown.velocity, unknown.yaw, unknown.stamp_s)
        """The last position, velocity, yaw and their stamp (MAVSDK keeps the last it heard)."""
        self.notice: tuple[object, float, str] = (None, -math.inf, "")
        """The newest text the stub had sent, and the latest warning then with its time."""

    def perform(self, request: VehicleAction, now: float) -> ActionResult:
        def command(cmd: int, *params: float) -> int:
            padded = (*params, *(math.nan,) * (7 - len(params)))
            return self.stub.command(cmd, padded, now)

        def set_mode(main: int, sub: int) -> int:
            base = 1 | (128 if self.stub.armed else 0)
            return command(mavlink.MAV_CMD_DO_SET_MODE, base, main, sub)

        action = request.action
        if action == Action.ARM:
            result = command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0)
        elif action == Action.TAKEOFF:
            if request.altitude_m is not None:
                self.stub.params["MIS_TAKEOFF_ALT"] = request.altitude_m
            result = command(mavlink.MAV_CMD_NAV_TAKEOFF)
        elif action == Action.LAND:
            result = command(mavlink.MAV_CMD_NAV_LAND)
        elif action == Action.HOLD:
            result = set_mode(*HOLD_MODE)
        else:
            result = set_mode(*OFFBOARD_MODE)
        ok = result == mavlink.MAV_RESULT_ACCEPTED
        return ActionResult(action, ok, "" if ok else f"MAV_RESULT {result}")

    def stream(self, sp: Setpoint, now: float) -> None:
        self.stub.offboard_setpoint(VehicleSetpoint(sp.position, sp.velocity, sp.yaw), now)

    def telemetry(self, now: float, arrival: float | None = None) -> Telemetry:
        """What MAVSDK would say now: the position only while the estimate is valid (PX4 stops
        LOCAL_POSITION_NED without one), the latest warning the autopilot sent. A fresh
        position is stamped ``arrival`` (default now), when it reaches the daemon, as the daemon
        stamps it."""
        stub, s = self.stub, self.stub.state
        valid = stub.position_valid
        if valid:
            self.fix = (s.position.copy(), s.velocity.copy(), s.yaw, now)
        stamp = self.fix[3]
        if arrival is not None and stamp == now:
            stamp = arrival
        newest = stub.texts[-1] if stub.texts else None
        if newest is not self.notice[0]:  # a text since the last sample: look again
            self.notice = (newest, *_latest_warning(stub.texts))
        _, notice_stamp, notice = self.notice
        return Telemetry(
            *self.fix[:3],
            armed=stub.armed,
            flight_mode=FLIGHT_MODES[stub.mode],
            in_air=not stub.on_ground,  # landed_state's ON_GROUND
            healthy=stub.prearm_ok and valid,
            connected=True,
            stamp_s=stamp,
            battery=stub.battery,
            notice=notice,
            notice_stamp_s=notice_stamp,
        )


def _latest_warning(texts: Sequence[tuple[float, int, str]]) -> tuple[float, str]:
    """The time and text of the latest of ``texts`` at WARNING or worse; ``(-inf, "")``: none."""
    warning = mavlink.MAV_SEVERITY_WARNING
    latest = ((t, text) for t, level, text in reversed(texts) if level <= warning)
    return next(latest, (-math.inf, ""))


@dataclass
class Clock:
    """When each kind of event next happens on the simulated clock."""

    scan: float
    sample: float
    tick: float
    tick_nominal: float
    brake: float = math.inf
    """The stall guard's brake, when a tick is late by ``stall_s``."""
    early: float = math.inf
    """No early tick before this: half a period after the last (none during an overrun)."""


class Flight:
    """One vehicle's lockstep flight: its core, its autopilot stub, its sensor and its timing
    draws, stepped by :func:`run` on the shared clock (one flight, or a fleet's)."""

    def __init__(
        self,
        scenario: Scenario,
        world: World,
        log: FlightLogWriter,
        config: CompanionConfig | None = None,
        on_tick: Callable[[TickRecord], None] | None = None,
        timing: Timing = PROFILES["ideal"],
        seed: int | None = None,
        on_scene: Callable[[Scene], None] | None = None,
    ) -> None:
        c = self.config = config or companion_config(scenario)
        self.scenario, self.world, self.log = scenario, world, log
        self.on_tick, self.on_scene, self.timing = on_tick, on_scene, timing
        self.rng = rng = np.random.default_rng(scenario.sensor.seed if seed is None else seed)
        self.core = Companion(c, record_epoch_s=0.0)
        self.core.scenes = on_scene is not None
        quiet = replace(autopilot_config(scenario, 0), streams=False)
        self.stub = px4.Autopilot(quiet, _Discard(), now=0.0)
        self.link = AutopilotLink(self.stub)
        self.emit = emitter(world, scenario.sensor, c.vehicle.id, "")
        self.scan_period = 1.0 / scenario.sensor.rate_hz
        self.tick_period = 1.0 / c.control.rate_hz
        self.clock = Clock(
            scan=float(rng.uniform(0.0, self.scan_period)) if timing.sensor_phase else 0.0,
            sample=0.0 if timing.telemetry_period_s else math.inf,
            tick=0.0,
            tick_nominal=0.0,
        )
        self.reports: list[tuple[float, int, Arrival]] = []  # heaps by arrival time
        self.fleet: list[tuple[float, int, Arrival]] = []
        self.samples: list[tuple[float, int, Telemetry]] = []
        self.seen = Telemetry.unknown()
        self.seen_order = -1
        self.results: list[ActionResult] = []
        self.last_setpoint: Setpoint | None = None
        self.navigating_since = math.inf
        self.order = itertools.count()
        self.steps: list[tuple[float, VehicleState]] = []
        """Physics steps whose truth is not logged yet (judged ``JUDGED_STEPS`` at a time)."""
        self.finished = False
        """Reached its goal, or out of time (a fleet's vehicle then goes on holding there)."""

    @property
    def next_event(self) -> float:
        c = self.clock
        return min(c.scan, c.sample, c.tick, c.brake)

    def physics(self, t: float) -> None:
        self.stub.advance(t)
        if self.stub.armed:
            self.steps.append((t, self.stub.state))
            if len(self.steps) >= JUDGED_STEPS:
                self.judge()

    def judge(self) -> None:
        for record in truth_records(self.steps, self.world):
            self.log.truth(record)
        self.steps.clear()

    def report(self, arrival: Arrival) -> None:
        """An obstacle report (the flight's sensor's, or one from outside), arriving at
        ``arrival.at_s``."""
        heapq.heappush(self.reports, (arrival.at_s, next(self.order), arrival))
        self._bring_forward()

    def _bring_forward(self) -> None:
        """The daemon's early tick (``control.early_ticks``): the next report's arrival, though
        no sooner than ``clock.early``, brings the next tick forward; the schedule goes on from
        it, a period at a time (keeping the old one gave gaps of 75 ms, and longer flights)."""
        c = self.clock
        if self.reports and self.config.control.early_ticks:
            at = max(self.reports[0][0], c.early)
            if at < c.tick:
                c.tick = c.tick_nominal = at

    def deliver(self, arrival: Arrival) -> None:
        """A neighbour's fleet message, arriving at ``arrival.at_s``."""
        heapq.heappush(self.fleet, (arrival.at_s, next(self.order), arrival))

    def event(self, now: float) -> TickOutputs | None:
        """The event due at ``now``; a tick's outputs when it was a tick."""
        clock, rng, timing, link = self.clock, self.rng, self.timing, self.link
        if now == clock.scan:
            n, e, _ = self.stub.state.position
            scan = self.emit((float(n), float(e)), self.stub.state.yaw, now, now)
            clock.scan += self.scan_period * (1 + rng.uniform(-1, 1) * timing.sensor_jitter)
            if rng.random() < timing.report_loss:
                return None
            delay = self.scenario.sensor.latency_s + timing.latency(
                rng, timing.report_latency_s, timing.report_jitter_s
            )
            if rng.random() < timing.report_reorder:
                delay += self.scan_period
            arrival = Arrival(
                scan.source,
                scan.payload,
                now + delay,
                scan.key if scan.keyed else "",
                scan.attachment,
            )
            self.report(arrival)
        elif now == clock.sample:
            delay = timing.latency(rng, timing.telemetry_latency_s, timing.telemetry_jitter_s)
            sample = link.telemetry(now, now + delay)
            heapq.heappush(self.samples, (now + delay, next(self.order), sample))
            clock.sample = now + timing.telemetry_period_s  # scheduled only with a stream
        elif now == clock.brake:  # the stall guard: a brake instead of the stale setpoint
            if self.last_setpoint is not None and self.core.mission.mode in OFFBOARD_MODES:
                tel = link.telemetry(now)
                link.stream(Setpoint.brake(tel.position, tel.yaw), now)
            clock.brake = math.inf
        else:
            return self._tick(now)
        return None

    def _tick(self, now: float) -> TickOutputs:
        while self.samples and self.samples[0][0] <= now:
            _, sampled, sample = heapq.heappop(self.samples)
            if sampled > self.seen_order:  # the newest sample that has arrived
                self.seen, self.seen_order = sample, sampled
        arrived = _due(self.reports, now)
        neighbours = _due(self.fleet, now)
        telemetry = self.seen if self.timing.telemetry_period_s else self.link.telemetry(now)
        started = time.perf_counter()
        out = self.core.step(
            TickInputs(telemetry, arrived, results=self.results, fleet=neighbours), now
        )
        self.results = [self.link.perform(action, now) for action in out.actions]
        if out.setpoint is not None:
            self.link.stream(out.setpoint, now)
        self.last_setpoint = out.setpoint
        elapsed_ms = (time.perf_counter() - started) * 1e3
        if self.on_scene is not None and out.scene is not None:
            self.on_scene(out.scene)
        assert out.record is not None
        record = timed(out.record, elapsed_ms)
        self.log.tick(record)
        if self.on_tick is not None:
            self.on_tick(record)
        if record.state == Mode.NAVIGATING:
            self.navigating_since = min(self.navigating_since, now)
        if record.reached or now - self.navigating_since > self.scenario.time_limit_s:
            self.finished = True
        _schedule_tick(
            self.clock, now, self.tick_period, self.config.control.stall_s, self.timing, self.rng
        )
        self._bring_forward()
        return out


def _due(heap: list[tuple[float, int, Arrival]], now: float) -> list[Arrival]:
    out = []
    while heap and heap[0][0] <= now:
        out.append(heapq.heappop(heap)[2])
    return out


def run(
    flights: Sequence[Flight],
    time_limit_s: float,
    speed: float | None = None,
    on_step: Callable[[float], None] | None = None,
    on_outputs: Callable[[Flight, TickOutputs, float], None] | None = None,
) -> None:
    """Step every flight's physics each 10 ms and their events in time order between, until
    every flight is finished (a one-vehicle flight: until it is) or the clock runs out.
    ``on_step`` sees each physics step's time after every flight has moved; ``on_outputs``
    each tick's outputs (a fleet's bus carries them to the neighbours)."""
    if not gc.get_freeze_count():  # once a process, as the daemon does after start-up: a
        gc.freeze()  # full collection looked at start-up's 150 000 objects, 50-90 ms a flight
    began = time.monotonic()
    due = [(f.next_event, i) for i, f in enumerate(flights)]  # a heap: the next of each flight
    heapq.heapify(due)
    for k in range(round((STARTUP_S + time_limit_s) / PHYSICS_DT_S) + 1):
        t = k * PHYSICS_DT_S
        for flight in flights:
            flight.physics(t)
        if on_step is not None:
            on_step(t)  # which may put reports, and so bring ticks forward
            due = [(f.next_event, i) for i, f in enumerate(flights)]
            heapq.heapify(due)
        horizon = t + PHYSICS_DT_S
        while due[0][0] < horizon:
            now, i = heapq.heappop(due)
            flight = flights[i]
            out = flight.event(now)
            heapq.heappush(due, (flight.next_event, i))
            if out is None:
                continue
            if on_outputs is not None:
                on_outputs(flight, out, now)
            if all(f.finished for f in flights):
                for f in flights:
                    f.judge()
                return
            if speed is not None:  # pacing for a person watching, not waiting for anything
                time.sleep(max(0.0, began + now / speed - time.monotonic()))
    for f in flights:
        f.judge()


def fly(
    scenario: Scenario,
    world: World,
    log: FlightLogWriter,
    config: CompanionConfig | None = None,
    speed: float | None = None,
    on_tick: Callable[[TickRecord], None] | None = None,
    timing: Timing = PROFILES["ideal"],
    seed: int | None = None,
    on_scene: Callable[[Scene], None] | None = None,
) -> FlightLog:
    """Fly ``scenario`` from the ground to its goal, or until its time limit after take-off,
    with ``timing``'s jitter, latency and losses drawn from ``seed`` (default: the scenario's
    sensor seed): the same seed, the same flight. ``on_scene`` sees each tick's scene after its
    setpoint, as the daemon's scene sinks do."""
    flight = Flight(scenario, world, log, config, on_tick, timing, seed, on_scene)
    run([flight], scenario.time_limit_s, speed)
    return log.log


def _schedule_tick(
    clock: Clock,
    now: float,
    period: float,
    stall_s: float,
    timing: Timing,
    rng: np.random.Generator,
) -> None:
    """The next tick: on schedule, give or take the jitter; after an overrun, as soon as the loop
    is free again (it does not burst to catch up), the stall guard braking if that is late."""
    periods = 1
    if rng.random() < timing.overrun_probability:
        low, high = timing.overrun_periods
        periods = int(rng.integers(low, high + 1))
    clock.tick_nominal += period
    if periods > 1:
        clock.tick_nominal = now + periods * period
    jitter = min(max(float(rng.normal(0.0, timing.tick_jitter_s)), -period / 2), period / 2)
    clock.tick = max(
        clock.tick_nominal + jitter if timing.tick_jitter_s else clock.tick_nominal, now + 1e-6
    )
    clock.early = now + period / 2 if periods == 1 else math.inf  # an overrun's loop is busy
    if clock.tick - now > stall_s:
        clock.brake = now + stall_s
