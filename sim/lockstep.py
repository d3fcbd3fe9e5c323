"""The companion's pipeline and the simulator stepped together on a simulated clock, no sockets.

The same stages the daemon runs (ingest of JSON reports, tracker, rolling grid, navigator,
governor), built from the same configuration, at the same rates, with the simulator's vehicle and
sensor; as fast as the CPU allows, or paced at ``speed`` times real time. The vehicle starts
airborne at the scenario's altitude, navigating (take-off is the autopilot's business and is
exercised by the real-time runs). Every tick and every physics step go to the flight log.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from companion.flight_log import FlightLog, FlightLogWriter, TickRecord, tick_record
from companion.ingest import Ingest
from companion.mission import Mode
from companion.perception import Perception
from companion.pipeline import VehicleState
from companion.settings import CompanionConfig, build_pipeline
from companion.tracker import Tracker
from sim.companion_config import companion_config
from sim.recording import truth_record
from sim.scenario import Scenario
from sim.sensor import Sensor
from sim.vehicle import Setpoint, State, step
from sim.world import World

PHYSICS_DT_S = 0.01


def fly(
    scenario: Scenario,
    world: World,
    log: FlightLogWriter,
    config: CompanionConfig | None = None,
    speed: float | None = None,
    on_tick: Callable[[TickRecord], None] | None = None,
) -> FlightLog:
    """Fly ``scenario`` from its start to its goal or its time limit, recording into ``log``."""
    c = config or companion_config(scenario)
    pipeline = build_pipeline(c)
    sensor = Sensor(world, scenario.sensor)
    perception = Perception(Ingest(c.ingest), Tracker(c.tracker))
    limits = scenario.vehicle.limits()
    state = State.at(*scenario.vehicle.start, -scenario.vehicle.altitude_m)
    goal = scenario.goal.position
    control_every = max(1, round(1.0 / (c.control.rate_hz * PHYSICS_DT_S)))
    scan_every = max(1, round(1.0 / (scenario.sensor.rate_hz * PHYSICS_DT_S)))
    command = Setpoint(position=state.position.copy())
    last_data = -np.inf
    began = time.monotonic()
    for k in range(round(scenario.time_limit_s / PHYSICS_DT_S)):
        t = k * PHYSICS_DT_S
        if k % scan_every == 0:
            report = sensor.scan(
                (float(state.position[0]), float(state.position[1])), state.yaw, t, t
            )
            perception.take([(report.source, report.to_json())], t)
            last_data = t
        if k % control_every == 0:
            clock = time.perf_counter()
            tracks = perception.tracker.estimates(t)
            vehicle = VehicleState(state.position, state.velocity, state.yaw)
            tick = pipeline.tick(
                vehicle, tracks, perception.drain_evidence(), goal, t - last_data, t
            )
            elapsed_ms = (time.perf_counter() - clock) * 1e3
            sp = tick.setpoint
            record = tick_record(
                t,
                Mode.NAVIGATING,
                state.position,
                state.velocity,
                sp,
                tick,
                pipeline.grid,
                tracks,
                elapsed_ms,
            )
            log.tick(record)
            if on_tick is not None:
                on_tick(record)
            if record.reached:
                break
            command = Setpoint(position=sp.position, velocity=sp.velocity, yaw=sp.yaw)
            if speed is not None:  # pacing for a person watching, not waiting for anything
                time.sleep(max(0.0, began + t / speed - time.monotonic()))
        state = step(state, command, limits, PHYSICS_DT_S)
        log.truth(truth_record(t + PHYSICS_DT_S, state, world))
    return log.log
