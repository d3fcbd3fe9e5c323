"""Judging a flight log: the flight's window, collisions as entries, the reference path."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from companion.core.record import TickRecord, TruthRecord
from companion.shell.flight_log import FlightLog, FlightLogWriter, read
from sim import flight
from sim.optimal import Reference, optimal_length
from sim.recording import header_for
from sim.scenario import Scenario
from sim.summary import summarize
from sim.world import Box, World

pytestmark = pytest.mark.own_clock

SCENARIO = Scenario.model_validate(
    {
        "name": "wall",
        "time_limit_s": 60,
        "vehicle": {"start": [0.0, 0.0], "altitude_m": 5.0, "radius_m": 0.5},
        "goal": {"position": [20.0, 0.0]},
        "obstacles": [{"kind": "box", "center": [10.0, 0.0], "size": [1.0, 4.0]}],
    }
)


def tick(t: float, state: str = "navigating", reached: bool = False, **kw: object) -> TickRecord:
    values: dict[str, object] = {
        "t": t,
        "state": state,
        "position": (0.0, 0.0, -5.0),
        "velocity": (0.0, 0.0, 0.0),
        "setpoint": None,
        "local_goal": None,
        "reasons": (),
        "virtual": (),
        "tracks": (),
        "tick_ms": 1.0,
        "reached": reached,
    } | kw
    return TickRecord.model_validate(values)


def truth(t: float, north: float, clearance: float) -> TruthRecord:
    return TruthRecord(t=t, position=(north, 0.0, -5.0), speed_mps=1.0, clearance_m=clearance)


def log_of(ticks: list[TickRecord], truths: list[TruthRecord]) -> FlightLog:
    header = header_for(SCENARIO, Path("/"), "lockstep", 0.25)
    return FlightLog(header, ticks, truths)


def test_the_flight_runs_from_navigation_to_the_goal_and_counts_each_contact_once() -> None:
    ticks = [tick(0.0, "takeoff"), tick(1.0), tick(2.0, reasons=("obstacles_stale",))]
    ticks += [tick(3.0, virtual=((1.0, 1.0), (1.0, 1.25))), tick(5.0, reached=True), tick(6.0)]
    clearances = [2.0, 0.4, 0.3, 0.6, 0.2, 0.2, 2.0]  # two entries below the 0.5 m radius
    truths = [truth(t, t, c) for t, c in zip(range(7), clearances, strict=True)]
    s = summarize(log_of(ticks, truths))
    assert s.reached
    assert s.time_s == 4.0
    assert s.path_length_m == 4.0  # truth from t = 1 to t = 5, 1 m a second
    assert s.collisions == 2
    assert s.min_clearance_m == 0.2
    assert s.virtual_obstacles == 2
    assert s.failsafes == ["obstacles_stale"]
    assert s.length_ratio == pytest.approx(4.0 / s.optimal_length_m, abs=1e-3)  # type: ignore[operator]


def test_stalls_count_from_the_autopilot_following_not_the_offboard_warm_up() -> None:
    """The warm-up streams setpoints to a vehicle holding still: not a stall. Once it follows,
    a hover counts, whatever the mode (here the autopilot drops out of OFFBOARD)."""
    modes = ["POSCTL"] * 13 + ["OFFBOARD"] * 17 + ["HOLD"] * 11  # 0.1 s apart: 1.3 s warm-up
    ticks = [tick(k / 10, flight_mode=m) for k, m in enumerate(modes)]
    still = [truth(k / 100, 0.0, 3.0).model_copy(update={"speed_mps": 0.0}) for k in range(150)]
    moving = [truth(1.5 + k / 100, (k + 1) / 100, 3.0) for k in range(150)]
    hover = [
        truth(3.0 + k / 100, 1.5, 3.0).model_copy(update={"speed_mps": 0.0}) for k in range(101)
    ]
    s = summarize(log_of(ticks, still + moving + hover))
    assert s.longest_stall_s == pytest.approx(1.0)  # the hover after 3.0 s, not the 1.3 s before
    without_modes = [r.model_copy(update={"flight_mode": None}) for r in ticks]  # an older log
    assert summarize(log_of(without_modes, still + moving)).longest_stall_s == pytest.approx(1.49)


def test_a_flight_that_never_reaches_has_no_length_ratio() -> None:
    s = summarize(log_of([tick(0.0), tick(9.0)], [truth(0.0, 0.0, 3.0), truth(9.0, 3.0, 3.0)]))
    assert not s.reached
    assert s.length_ratio is None
    assert s.time_s == 9.0


def test_the_reference_path_goes_round_the_inflated_obstacle() -> None:
    world = World((Box((10.0, 0.0), (1.0, 4.0)),))
    straight = optimal_length(World(), (0.0, 0.0), (20.0, 0.0), 0.5, 0.25)
    assert straight == pytest.approx(20.0, abs=0.25)
    around = optimal_length(world, (0.0, 0.0), (20.0, 0.0), 0.5, 0.25)
    assert around is not None
    assert around > 2 * math.hypot(10.0, 2.5)  # at least past the corner, radius included
    assert around < 2 * math.hypot(10.0, 2.5) * 1.09  # octile within 8 % of the any-angle
    room = [((17.0, 0.0), (1.0, 7.0)), ((23.0, 0.0), (1.0, 7.0))]
    room += [((20.0, -3.0), (7.0, 1.0)), ((20.0, 3.0), (7.0, 1.0))]
    walled_in = World(tuple(Box(c, size) for c, size in room))  # a closed room round the goal
    assert optimal_length(walled_in, (0.0, 0.0), (20.0, 0.0), 0.5, 0.25) is None


def test_a_fleets_shared_reference_gives_each_pair_its_own_length() -> None:
    world = World(tuple(Box((10.0, e), (1.0, 3.0)) for e in (-8.0, 0.0, 8.0)))
    pairs = [((0.0, e), (20.0, -e)) for e in (-8.0, 0.0, 8.0)]
    shared = Reference(world, [p for pair in pairs for p in pair], 0.5, 0.25)
    for start, goal in pairs:
        assert shared.length(start, goal) == optimal_length(world, start, goal, 0.5, 0.25)


def test_the_grid_form_of_clearance_equals_the_point_form() -> None:
    world = World((Box((10.0, 0.0), (1.0, 4.0)),))
    points = np.random.default_rng(0).uniform(-5.0, 25.0, size=(50, 2))
    grid = world.clearances(points, 0.0)
    assert grid == pytest.approx([world.clearance((float(n), float(e)), 0.0) for n, e in points])


def test_a_written_log_reads_back_equal(tmp_path: Path) -> None:
    path = tmp_path / "f.mcap"
    with FlightLogWriter(header_for(SCENARIO, Path("/"), "lockstep", 0.25), path) as w:
        w.tick(tick(0.0))
        w.truth(truth(0.01, 0.0, 3.0))
        w.tick(tick(0.05, reached=True))
    back = read(path)
    assert back == w.log


def test_a_flight_with_no_obstacle_logs_no_clearance_and_reads_back(tmp_path: Path) -> None:
    open_field = SCENARIO.model_copy(update={"name": "open-field", "obstacles": []})
    path = tmp_path / "open-field.mcap"
    flight.fly(open_field, Path("/"), "lockstep", path)
    back = read(path)  # an infinite clearance was written as null, and refused here
    assert back.truth
    assert all(r.clearance_m is None for r in back.truth)
    s = summarize(back)
    assert s.reached
    assert s.collisions == 0
    assert s.min_clearance_m is None
