"""Lockstep: the companion core and the simulator stepped together on a simulated clock.

The same core the daemon runs (``companion.core.companion.Companion``), built from the same
configuration, fed the same kinds of inputs at the same rates: obstacle reports as the sensor's
JSON bytes with their arrival times, telemetry, the results of vehicle actions. The autopilot is
the simulator's own PX4 stub (``sim.autopilot.Autopilot``), asked what MAVSDK would ask of it
(arm, take-off, OFFBOARD, hold, land, setpoints), so a lockstep flight starts on the ground,
disarmed, and goes through arming, take-off and the offboard warm-up like a real one. As fast as
the CPU allows, or paced at ``speed`` times real time. Every tick and every physics step while
armed go to the flight log.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from companion.core.companion import (
    ActionResult,
    Arrival,
    Companion,
    TickInputs,
    VehicleAction,
)
from companion.core.mission import Action, Mode
from companion.core.record import TickRecord
from companion.core.types import Setpoint, Telemetry
from companion.shell.config import CompanionConfig
from companion.shell.flight_log import FlightLog, FlightLogWriter
from sim import autopilot as px4
from sim.app import autopilot_config
from sim.companion_config import companion_config
from sim.recording import truth_record
from sim.scenario import Scenario
from sim.sensor import Sensor
from sim.vehicle import Setpoint as VehicleSetpoint
from sim.world import World

PHYSICS_DT_S = 0.01
STARTUP_S = 40.0
"""Allowed for arming and taking off before the scenario's time limit starts (as in real time)."""
FLIGHT_MODES = {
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


class _Discard:
    """The stub's MAVLink output, unread: lockstep reads the vehicle's state itself."""

    def write(self, packet: bytes) -> None:
        pass


class AutopilotLink:
    """The stub, asked what MAVSDK asks of a PX4 (``docs/mavsdk4.md``), on the simulated clock."""

    def __init__(self, stub: px4.Autopilot) -> None:
        self.stub = stub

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

    def telemetry(self, now: float) -> Telemetry:
        s = self.stub.state
        return Telemetry(
            position=s.position.copy(),
            velocity=s.velocity.copy(),
            yaw=s.yaw,
            armed=self.stub.armed,
            flight_mode=FLIGHT_MODES[self.stub.mode],
            in_air=self.stub.landed_state != mavlink.MAV_LANDED_STATE_ON_GROUND,
            healthy=True,
            connected=True,
            stamp_s=now,
        )


def fly(
    scenario: Scenario,
    world: World,
    log: FlightLogWriter,
    config: CompanionConfig | None = None,
    speed: float | None = None,
    on_tick: Callable[[TickRecord], None] | None = None,
) -> FlightLog:
    """Fly ``scenario`` from the ground to its goal, or until its time limit after take-off."""
    c = config or companion_config(scenario)
    core = Companion(c, record_epoch_s=0.0)
    stub = px4.Autopilot(autopilot_config(scenario, 0), _Discard(), now=0.0)
    link = AutopilotLink(stub)
    sensor = Sensor(world, scenario.sensor)
    control_every = max(1, round(1.0 / (c.control.rate_hz * PHYSICS_DT_S)))
    scan_every = max(1, round(1.0 / (scenario.sensor.rate_hz * PHYSICS_DT_S)))
    in_transit: list[Arrival] = []
    results: list[ActionResult] = []
    navigating_since = math.inf
    began = time.monotonic()
    for k in range(round((STARTUP_S + scenario.time_limit_s) / PHYSICS_DT_S) + 1):
        t = k * PHYSICS_DT_S
        stub.advance(t)
        if stub.armed:
            log.truth(truth_record(t, stub.state, world))
        if k % scan_every == 0:
            n, e, _ = stub.state.position
            report = sensor.scan((float(n), float(e)), stub.state.yaw, t, t)
            arrival = t + scenario.sensor.latency_s
            in_transit.append(Arrival(report.source, report.to_json(), arrival))
        if k % control_every:
            continue
        arrived = [a for a in in_transit if a.at_s <= t]
        in_transit = [a for a in in_transit if a.at_s > t]
        clock = time.perf_counter()
        out = core.step(TickInputs(link.telemetry(t), arrived, results=results), t)
        results = [link.perform(action, t) for action in out.actions]
        if out.setpoint is not None:
            link.stream(out.setpoint, t)
        elapsed_ms = (time.perf_counter() - clock) * 1e3
        assert out.record is not None
        record = out.record.model_copy(update={"tick_ms": round(elapsed_ms, 3)})
        log.tick(record)
        if on_tick is not None:
            on_tick(record)
        if record.state == Mode.NAVIGATING:
            navigating_since = min(navigating_since, t)
        if record.reached or t - navigating_since > scenario.time_limit_s:
            break
        if speed is not None:  # pacing for a person watching, not waiting for anything
            time.sleep(max(0.0, began + t / speed - time.monotonic()))
    return log.log
