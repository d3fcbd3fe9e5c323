"""The companion's pipeline flies every shipped scenario in lockstep with the simulator."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.lockstep import fly
from sim.scenario import SHIPPED, load

SCENARIOS = sorted(p.stem for p in SHIPPED.glob("*.toml"))


@pytest.mark.parametrize("name", SCENARIOS)
def test_shipped_scenario_reaches_the_goal_without_collision(name: str, movingai: Path) -> None:
    scenario, world = load(SHIPPED / f"{name}.toml")
    flight = fly(scenario, world)
    assert flight.reached, f"{name}: stopped at {flight.trajectory[-1]} after {flight.time_s} s"
    assert flight.collisions == 0
    assert flight.min_clearance_m > scenario.vehicle.radius_m
    assert flight.time_s < scenario.time_limit_s
