"""The companion's pipeline and the simulator stepped together on a simulated clock, no sockets.

The same stages the daemon runs (ingest of JSON reports, tracker, rolling grid, navigator,
governor) at the same rates, with the simulator's vehicle and sensor; as fast as the CPU allows.
The vehicle starts airborne at the scenario's altitude (take-off is the autopilot's business and
is exercised by the real-time runs). The outcome is judged on the true world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from companion.governor import GovernorConfig
from companion.ingest import Ingest, IngestConfig
from companion.navigator import NavigatorConfig
from companion.perception import Perception
from companion.pipeline import Pipeline, StalenessConfig, VehicleState
from companion.rolling_grid import GridConfig
from companion.tracker import Tracker
from sim.scenario import Scenario
from sim.sensor import Sensor
from sim.vehicle import Setpoint, State, step
from sim.world import World


@dataclass
class Flight:
    """What happened: judged against the true world."""

    scenario: str
    reached: bool = False
    collisions: int = 0
    min_clearance_m: float = math.inf
    time_s: float = 0.0
    path_length_m: float = 0.0
    virtual_obstacles: int = 0
    reasons: set[str] = field(default_factory=set)
    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)
    """(t, north, east, speed) at every control tick."""


@dataclass(frozen=True)
class Rates:
    control_hz: float = 20.0
    physics_dt_s: float = 0.01


def fly(
    scenario: Scenario,
    world: World,
    rates: Rates = Rates(),
    grid: GridConfig | None = None,
    navigator: NavigatorConfig | None = None,
) -> Flight:
    """Fly ``scenario`` from its start to its goal or its time limit."""
    v = scenario.vehicle
    pipeline = Pipeline.build(
        grid or GridConfig(),
        navigator or NavigatorConfig(cruise_speed_mps=min(2.0, v.max_speed_mps)),
        GovernorConfig(max_speed_mps=v.max_speed_mps, max_accel_mps2=v.max_accel_mps2),
        StalenessConfig(),
        v.radius_m,
        v.altitude_m,
        rates.control_hz,
    )
    sensor = Sensor(world, scenario.sensor)
    perception = Perception(Ingest(IngestConfig()), Tracker())
    limits = v.limits()
    state = State.at(v.start[0], v.start[1], -v.altitude_m)
    goal = scenario.goal.position
    flight = Flight(scenario.name)
    control_every = round(1.0 / (rates.control_hz * rates.physics_dt_s))
    scan_every = max(1, round(1.0 / (scenario.sensor.rate_hz * rates.physics_dt_s)))
    command = Setpoint(position=state.position.copy())
    last_data = -math.inf
    colliding = False
    for k in range(round(scenario.time_limit_s / rates.physics_dt_s)):
        t = k * rates.physics_dt_s
        north, east = float(state.position[0]), float(state.position[1])
        if k % scan_every == 0:
            report = sensor.scan((north, east), state.yaw, t, t)
            perception.take([(report.source, report.to_json())], t)
            last_data = t
        if k % control_every == 0:
            tick = pipeline.tick(
                VehicleState(state.position, state.velocity, state.yaw),
                perception.tracker.estimates(t),
                perception.drain_evidence(),
                goal,
                t - last_data,
                t,
            )
            flight.reasons.update(tick.reasons)
            if tick.decision is not None:
                flight.virtual_obstacles += len(tick.decision.virtual)
                if tick.decision.reached:
                    flight.reached = True
                    flight.time_s = t
                    break
            sp = tick.setpoint
            command = Setpoint(position=sp.position, velocity=sp.velocity, yaw=sp.yaw)
            flight.trajectory.append((t, north, east, float(np.hypot(*state.velocity[:2]))))
        previous = state.position[:2].copy()
        state = step(state, command, limits, rates.physics_dt_s)
        flight.path_length_m += float(np.hypot(*(state.position[:2] - previous)))
        clearance = world.clearance((float(state.position[0]), float(state.position[1])), t)
        flight.min_clearance_m = min(flight.min_clearance_m, clearance)
        now_colliding = clearance < v.radius_m
        flight.collisions += now_colliding and not colliding
        colliding = now_colliding
    else:
        flight.time_s = scenario.time_limit_s
    return flight
