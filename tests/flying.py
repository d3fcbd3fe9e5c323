"""In the loop: the real daemon (real MAVSDK, real Zenoh on 127.0.0.1) flying the simulator."""

from __future__ import annotations

import contextlib
import math
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

from companion.core.mission import Mode
from sim import flight, realtime
from sim.realtime import Flying
from sim.scenario import AutopilotSpec, Scenario, load, resolve
from sim.suite import TARGET_STALL_S
from sim.summary import Summary, summarize
from sim.udp_links import GCS_PORT
from tests.aio import condition


@contextlib.asynccontextmanager
async def flying(
    name: str,
    instance: int,
    autopilot: dict[str, Any] | None = None,
    gcs_port: int = GCS_PORT,
    **sections: Any,
) -> AsyncIterator[Flying]:
    """The simulator for shipped scenario ``name`` (with ``autopilot`` as its ``[autopilot]``
    section) and the daemon flying it."""
    scenario, world = load(resolve(name))
    if autopilot is not None:
        scenario = scenario.model_copy(update={"autopilot": AutopilotSpec(**autopilot)})
    async with realtime.flying(scenario, world, instance, gcs_port=gcs_port, **sections) as f:
        yield f


async def navigating(f: Flying, speed: float = 0.5, timeout: float = 40.0) -> None:
    """Until the daemon is navigating and the vehicle moves."""
    await condition(
        lambda: (
            f.daemon.core.mission.mode == Mode.NAVIGATING
            and math.hypot(*f.truth.state.velocity[:2]) > speed
        ),
        timeout,
    )


def assert_flown_well(s: Summary) -> None:
    """The suite's judgement of one flight: a reachable goal reached, no contact, clearance."""
    assert s.reachable, f"{s.scenario}: no path exists on the true world"
    assert s.reached, f"{s.scenario}: goal not reached in {s.time_s} s"
    assert s.collisions == 0, f"{s.scenario}: {s.collisions} collisions"
    assert s.min_clearance_m is not None
    assert s.min_clearance_m > s.radius_m, f"{s.scenario}: clearance {s.min_clearance_m} m"


def outcome(s: Summary) -> tuple[bool, bool]:
    return s.reached, s.collisions == 0


LOCKSTEP_RUNS = 3
TIME_TOLERANCE = (0.75, 1.3)
"""Real time's flight time against the fastest and the slowest seeded lockstep flight, allowed;
plus 2 s for take-off timing."""


def assert_agrees_with_lockstep(real: Summary, scenario: Scenario, base: Path) -> None:
    """The same outcome as every seeded ``realistic`` lockstep flight, no stall in any, and a
    flight time within their spread, widened by the tolerance: one real flight is one more draw
    of the same timing (movingai-room's seeds fly 88-137 s; a real one flew 73 s)."""
    stepped = []
    for seed in range(LOCKSTEP_RUNS):
        seeded = scenario.model_copy(
            update={"sensor": scenario.sensor.model_copy(update={"seed": seed})}
        )
        stepped.append(summarize(flight.fly(seeded, base, "lockstep", timing="realistic")))
    assert {outcome(s) for s in stepped} == {outcome(real)}
    assert max(s.longest_stall_s for s in [real, *stepped]) < TARGET_STALL_S
    times = sorted(s.time_s for s in stepped)
    low, high = TIME_TOLERANCE
    assert low * times[0] - 2.0 <= real.time_s <= high * times[-1] + 2.0, (real.time_s, times)
