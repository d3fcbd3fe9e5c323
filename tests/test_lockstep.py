"""The companion's pipeline flies the shipped suite and 25 seeded random scenarios in lockstep
(every kind the generator writes; ``companion suite --lockstep --seeds 200`` is the measure)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from sim import flight, suite
from sim.generate import generated
from sim.scenario import SHIPPED, load
from sim.summary import summarize
from tests.flying import assert_flown_well

pytestmark = pytest.mark.own_clock

SCENARIOS = sorted(p.stem for p in SHIPPED.glob("*.toml"))
SEEDS = 25


@pytest.mark.parametrize("name", SCENARIOS)
def test_shipped_scenario_reaches_the_goal_without_collision(name: str) -> None:
    path = SHIPPED / f"{name}.toml"
    scenario, _ = load(path)
    summary = summarize(flight.fly(scenario, path.parent, "lockstep"))
    assert_flown_well(summary)
    assert summary.time_s < scenario.time_limit_s
    assert summary.failsafes == []


def test_seeded_random_scenarios_are_flown_safely_and_near_optimally(tmp_path: Path) -> None:
    cases = [suite.Entry(generated(seed), Path("/")) for seed in range(SEEDS)]
    kinds = {c.scenario.name.split("-")[0] for c in cases}
    assert kinds >= {"forest", "maze", "room", "random", "trap", "corridor", "crossing"}
    results = suite.run(cases, "lockstep", tmp_path, jobs=2)
    assert len(results) == SEEDS
    for summary in results:
        assert_flown_well(summary)
    met, line = suite.verdict(results)
    assert met, line


def test_the_same_seed_generates_the_same_scenario() -> None:
    assert generated(7) == generated(7)
    assert generated(7) != generated(9)
    assert generated(4) != generated(6)


def test_a_lockstep_flight_starts_on_the_ground_and_goes_through_the_mission() -> None:
    path = SHIPPED / "paper-example.toml"
    scenario, _ = load(path)
    log = flight.fly(scenario, path.parent, "lockstep")
    states = [s for s, _ in itertools.groupby(r.state for r in log.ticks)]
    if states[0] == "waiting_for_link":  # realistic timing: no telemetry has arrived at t = 0
        states = states[1:]
    assert states[:4] == ["ready", "arming", "takeoff", "navigating"]
    assert log.truth[0].position[2] == pytest.approx(0.0, abs=0.05)  # armed on the ground
    assert log.ticks[-1].reached
