"""The companion's pipeline flies the shipped suite and 25 seeded random scenarios in lockstep
(every kind the generator writes; ``companion suite --lockstep --seeds 200`` is the measure)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from mcap.reader import make_reader

from companion.core.companion import Arrival
from companion.core.record import TickRecord
from companion.shell.flight_log import FlightLogWriter
from sim import flight, lockstep, suite
from sim.companion_config import companion_config
from sim.generate import generated
from sim.recording import header_for
from sim.scenario import SHIPPED, build_world, load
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


def _topics(log: Path) -> set[str]:
    with log.open("rb") as f:
        return {c.topic for c in make_reader(f).get_summary().channels.values()}  # type: ignore[union-attr]


def test_the_suite_logs_the_scene_only_for_a_flight_that_missed_and_flies_it_the_same(
    tmp_path: Path,
) -> None:
    path = SHIPPED / "paper-example.toml"
    scenario, _ = load(path)
    cut_short = scenario.model_copy(update={"name": "cut-short", "time_limit_s": 2.0})
    cases = [suite.Entry(scenario, path.parent), suite.Entry(cut_short, path.parent)]
    passed, missed = suite.run(cases, "lockstep", tmp_path, jobs=1)
    assert suite.misses(passed) == []
    assert suite.misses(missed) == ["goal"]
    assert "/companion/scene" not in _topics(tmp_path / "paper-example.mcap")
    assert "/sim/truth" in _topics(tmp_path / "paper-example.mcap")
    assert "/companion/scene" in _topics(tmp_path / "cut-short.mcap")
    lean = summarize(flight.fly(cut_short, path.parent, "lockstep"))  # no log: no scene
    timing = {"tick_p99_ms"}  # the one figure that is the machine's, not the flight's
    assert missed.model_dump(exclude=timing) == lean.model_dump(exclude=timing)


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


def test_the_truth_judged_in_batches_has_every_physics_step_while_armed_to_the_end() -> None:
    path = SHIPPED / "paper-example.toml"
    scenario, _ = load(path)
    log = flight.fly(scenario, path.parent, "lockstep")
    times = [r.t for r in log.truth]
    assert len(times) > 3 * lockstep.JUDGED_STEPS
    gaps = {round(b - a, 6) for a, b in itertools.pairwise(times)}
    assert gaps == {lockstep.PHYSICS_DT_S}  # none skipped, none judged twice
    assert times[-1] >= log.ticks[-1].t - lockstep.PHYSICS_DT_S  # the last batch too


@pytest.mark.parametrize("early", [True, False])
def test_a_report_between_ticks_brings_the_next_tick_forward_as_the_daemons_does(
    early: bool,
) -> None:
    """``control.early_ticks``: the tick after a report's arrival comes at the arrival, though
    no sooner than half a period after the last tick; without, on the schedule."""
    path = SHIPPED / "paper-example.toml"
    scenario, _ = load(path)
    config = companion_config(scenario, control={"early_ticks": early})
    header = header_for(scenario, path.parent, "lockstep", config.grid.resolution_m)
    ticks: list[TickRecord] = []
    world = build_world(scenario, path.parent)
    f = lockstep.Flight(scenario, world, FlightLogWriter(header), config, ticks.append)
    arrivals: list[float] = []

    def put(t: float) -> None:  # every 0.3 s, at phases the 0.1 s steps turn through
        if t >= 8.0 and t - (arrivals[-1] if arrivals else 0.0) >= 0.3 and len(arrivals) < 12:
            arrivals.append(t + 0.003 * len(arrivals) % 0.05)
            f.report(Arrival("test", b"{}", arrivals[-1]))

    lockstep.run([f], scenario.time_limit_s, on_step=put)
    times = [r.t for r in ticks]
    assert len(arrivals) == 12
    for at in arrivals:
        last = max(t for t in times if t < at - 1e-4)
        answer = min(t for t in times if t >= at - 1e-4)
        expected = max(at, last + 0.025) if early else last + 0.05
        assert answer == pytest.approx(expected, abs=2e-4)
