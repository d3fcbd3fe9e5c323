"""In the loop: the real daemon (real MAVSDK, real Zenoh on 127.0.0.1) flying the simulator."""

from __future__ import annotations

import contextlib
import math
from collections.abc import AsyncIterator
from typing import Any

from companion.core.mission import Mode
from sim import realtime
from sim.realtime import Flying
from sim.scenario import load, resolve
from sim.summary import Summary
from tests.aio import condition


@contextlib.asynccontextmanager
async def flying(name: str, instance: int, **sections: Any) -> AsyncIterator[Flying]:
    """The simulator for shipped scenario ``name`` and the daemon flying it."""
    scenario, world = load(resolve(name))
    async with realtime.flying(scenario, world, instance, **sections) as f:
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
