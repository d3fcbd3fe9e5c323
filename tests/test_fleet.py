"""The fleet: neighbours' messages judged, painted by right of way, stale ones grown; and
vehicles that share the sky in lockstep keep apart where vehicles that share nothing collide."""

from __future__ import annotations

import json
import math
import signal
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from companion.core.companion import Arrival, Companion, TickInputs
from companion.core.config import CoreConfig
from companion.core.fleet import (
    STRAIGHT_M,
    Fleet,
    FleetSection,
    cell_of,
    intent_along,
    neighbourhood,
    parse_key,
    state_key,
)
from companion.core.rolling_grid import GridConfig, RollingGrid
from companion.core.types import Telemetry, Tracks
from sim import fleet, fleet_realtime
from sim.fleet_scenarios import over_forest
from sim.scenario import FLEETS, FleetScenario, ScenarioError, load, load_any
from tests.processes import (
    COMPANION,
    descendants,
    from_a_terminal,
    still_running,
    wait_for_line,
)
from tests.test_hostile_inputs import flying, navigating

CONFIG = FleetSection(enabled=True)


def message(
    vehicle: str = "b", position: tuple[float, float] = (0.0, 0.0), **fields: object
) -> bytes:
    body: dict[str, object] = {
        "schema": "companion.fleet_state/1",
        "vehicle": vehicle,
        "position_m": list(position),
        "velocity_mps": [0.0, 2.0],
        "radius_m": 0.4,
        "uncertainty_m": 0.1,
        "state": "navigating",
        "intent": [[0.0, position[0], position[1]], [1.5, position[0], position[1] + 3.0]],
    }
    return json.dumps(body | fields).encode()


def key_for(vehicle: str = "b", position: tuple[float, float] = (0.0, 0.0)) -> str:
    return state_key("fleet", cell_of(*position, CONFIG.cell_m), vehicle)


def test_the_keys_name_the_cell_and_a_vehicle_listens_to_the_nine_around_it() -> None:
    key = state_key("fleet", cell_of(-1.0, 61.0, 30.0), "v7")
    assert key == "fleet/cell/-1/2/v7/state"
    assert parse_key(key) == ((-1, 2), "v7")
    assert parse_key("fleet/v7/state") is None
    assert parse_key("fleet/cell/x/2/v7/state") is None
    listened = neighbourhood("fleet", (0, 0))
    assert len(listened) == 9
    assert "fleet/cell/-1/1/*/state" in listened
    heard = Fleet(CONFIG, "a", "fleet")
    assert heard.listens_to((1.0, 1.0), "fleet/cell/1/-1/x/state")
    assert not heard.listens_to((1.0, 1.0), "fleet/cell/2/0/x/state")


def test_state_goes_out_at_the_configured_rate_from_jittered_ticks_with_no_burst() -> None:
    """20 Hz ticks, each a few ms early or late, and a 0.1 s period: ten sends a second (it
    used to wait a whole period from the last send, so every 2 or 3 ticks, 7.7 a second);
    after a 2 s stall one send, not a burst to catch up."""
    sender = Fleet(CONFIG, "a", "fleet")
    rng = np.random.default_rng(0)
    ticks = np.arange(0.0, 10.0, 0.05) + rng.uniform(-0.005, 0.005, 200)
    assert sum(sender.due(float(t)) for t in ticks) in (99, 100, 101)
    after_stall = [sender.due(12.0 + 0.05 * k) for k in range(4)]
    assert after_stall == [True, False, True, False]


@pytest.mark.parametrize(
    ("key", "payload", "kind"),
    [
        (key_for("c"), message("b"), "identity"),
        (key_for("b", (100.0, 0.0)), message("b"), "wrong_cell"),
        (key_for(), message(radius_m=math.nan), "invalid"),
        (key_for(), b"[" * 4000, "invalid"),
        (key_for(), b"\xff\xfe", "invalid"),
        (key_for(), message(position_m=[1e308 * 10, 0]), "invalid"),
        (key_for(), message(intent=[[1.0, 0, 0], [0.5, 0, 1]]), "intent"),
        (key_for(), message(intent=[[0.0, 0, 0]] * 40), "invalid"),
        (key_for(), message(extra=1), "invalid"),
        (key_for(), b" " * 5000, "too_large"),
        ("fleet/b/state", message(), "not_fleet_key"),
    ],
)
def test_a_bad_fleet_message_is_refused_counted_and_changes_nothing(
    key: str, payload: bytes, kind: str
) -> None:
    heard = Fleet(CONFIG, "a", "fleet")
    why = heard.take(key, payload, 1.0)
    assert why is not None
    assert why.startswith(kind)
    assert heard.rejected == {kind: 1}
    assert heard.neighbours == {}
    assert heard.tracks(1.0, (0.0, 0.0), 30.0) == []


def test_only_so_many_neighbours_are_followed_while_they_are_live() -> None:
    heard = Fleet(FleetSection(enabled=True, max_neighbours=2), "a", "fleet")
    for name in ("b", "c"):
        assert heard.take(key_for(name), message(name), 1.0) is None
    why = heard.take(key_for("d"), message("d"), 1.1)
    assert why is not None
    assert why.startswith("too_many")
    assert heard.take(key_for("d"), message("d"), 5.0) is None  # b's place, long silent
    assert sorted(heard.neighbours) == ["c", "d"]


def test_its_own_message_heard_back_is_nothing_to_avoid() -> None:
    heard = Fleet(CONFIG, "a", "fleet")
    assert heard.take(key_for("a"), message("a"), 1.0) is None
    assert heard.tracks(1.0, (0.0, 0.0), 30.0) == []


def painted(vehicle: str, now: float = 1.0) -> np.ndarray:
    """The occupancy a vehicle named ``vehicle`` at the origin paints for neighbour ``b``
    at (0, 0) whose intent goes 3 m east in 1.5 s."""
    heard = Fleet(CONFIG, vehicle, "fleet")
    assert heard.take(key_for(), message(), 1.0) is None
    grid = RollingGrid(GridConfig(size_m=20.0), 0.4)
    grid.recentre(0.0, 0.0)
    return grid.occupancy(grid.footprints(Tracks.of(heard.tracks(now, (0.0, 0.0), 30.0), now)), now)


def test_a_vehicle_gives_way_to_the_ids_before_it_and_stands_on_against_the_rest() -> None:
    grid = RollingGrid(GridConfig(size_m=20.0), 0.4)
    grid.recentre(0.0, 0.0)
    ahead = grid.to_cell(0.0, 2.5)  # on b's intent, beyond its disc
    give_way, stand_on = painted("c"), painted("a")
    assert give_way[ahead[1], ahead[0]], "c gives way to b: b's intent is an obstacle"
    assert not stand_on[ahead[1], ahead[0]], "a stands on: only b's disc"
    here = grid.to_cell(0.0, 0.0)
    assert stand_on[here[1], here[0]]
    assert give_way[here[1], here[0]]


def test_a_silent_neighbour_is_a_disc_that_grows_and_then_is_forgotten() -> None:
    heard = Fleet(CONFIG, "c", "fleet")
    heard.take(key_for(), message(), 1.0)
    (fresh,) = heard.tracks(1.1, (0.0, 0.0), 30.0)  # one straight intent: one sweep
    assert fresh.position_m == pytest.approx((0.0, 0.2))
    assert fresh.sweep_m == pytest.approx((0.0, 2.8))
    (stale,) = heard.tracks(3.0, (0.0, 0.0), 30.0)
    grown = 0.4 + 0.1 + STRAIGHT_M + CONFIG.max_speed_mps * 2.0
    assert stale.size_m[0] == pytest.approx(2 * grown)
    assert stale.sweep_m == (0.0, 0.0)
    assert stale.position_m == pytest.approx((0.0, 3.0))  # where it meant to be
    heard.take(key_for(), message(), 3.0)
    heard.lost("b")
    assert len(heard.tracks(3.0, (0.0, 0.0), 30.0)) == 1, "liveliness ended: a disc at once"
    assert heard.tracks(3.0 + CONFIG.forget_after_s + 0.1, (0.0, 0.0), 30.0) == []
    assert heard.neighbours == {}


def test_an_intent_is_swept_once_per_straight_stretch_and_far_ones_are_not_painted() -> None:
    heard = Fleet(CONFIG, "c", "fleet")
    corner = [[0.0, 0, 0], [0.5, 0, 1], [1.0, 0, 2], [1.5, 1, 2], [2.0, 2, 2], [2.5, 2, 2]]
    heard.take(key_for(), message(intent=corner), 1.0)
    sweeps = [t.sweep_m for t in heard.tracks(1.0, (0.0, 0.0), 30.0)]
    assert sweeps == [pytest.approx((0.0, 2.0)), pytest.approx((2.0, 0.0))]
    assert heard.tracks(1.0, (40.0, 0.0), 30.0) == []


def test_the_intent_is_the_plan_flown_at_the_commanded_speed() -> None:
    path = [(0.0, 2.0), (4.0, 2.0)]
    intent = intent_along(path, (0.0, 0.0), 2.0, 3.0, 0.5)
    assert intent[0] == (0.0, 0.0, 0.0)
    assert intent[2] == (1.0, 0.0, 2.0)
    assert intent[-1] == (3.0, 4.0, 2.0)  # the path's end, held
    assert intent_along(path, (0.0, 0.0), 0.0, 3.0, 0.5) == ((0.0, 0.0, 0.0),)


def test_the_core_publishes_on_its_cell_and_plans_around_a_neighbour() -> None:
    config = CoreConfig.model_validate(
        {"vehicle": {"id": "c"}, "fleet": {"enabled": True}, "mission": {"goal": [0.0, 10.0]}}
    )
    core = Companion(config)
    flying = replace(
        Telemetry.unknown(),
        position=np.array([0.0, 0.0, -5.0]),
        velocity=np.zeros(3),
        stamp_s=1.0,
        connected=True,
    )
    arrival = Arrival("fleet", message("b", (0.0, 5.0)), 1.0, key_for("b", (0.0, 5.0)))
    out = core.step(TickInputs(flying, fleet=[arrival]), 1.0)
    published = [p for p in out.publish if p.topic == "fleet_state"]
    assert published[0].schema == published[0].body["schema"]
    assert [p.key for p in published] == ["fleet/cell/0/0/c/state"]
    assert published[0].body["vehicle"] == "c"
    assert core.status(1.0)["fleet"]["neighbours"] == 1
    assert core.subscriptions() == neighbourhood("fleet", (0, 0))


@pytest.mark.parametrize(("policy", "flies_on"), [("hold", False), ("continue", True)])
def test_with_no_router_it_holds_or_flies_on_as_configured_and_says_so(
    policy: str, flies_on: bool
) -> None:
    core = navigating(vehicle={"id": "c"}, fleet={"enabled": True, "when_isolated": policy})

    def speed_after(ticks: range, isolated: bool) -> float:
        for k in ticks:
            out = core.step(TickInputs(flying(0.05 * k), fleet_isolated=isolated), 0.05 * k)
        assert out.setpoint is not None
        return float(np.hypot(*out.setpoint.velocity[:2]))

    assert (speed_after(range(8), isolated=True) > 0.2) == flies_on
    assert "fleet_isolated" in core.status(0.4)["reasons"]
    assert core.status(0.4)["fleet"]["isolated"]
    assert speed_after(range(8, 16), isolated=False) > 0.2  # a router again: on its way
    assert "fleet_isolated" not in core.status(0.8)["reasons"]


def test_a_fleet_config_that_would_not_hear_its_window_is_refused() -> None:
    with pytest.raises(ValueError, match=r"half grid\.size_m"):
        CoreConfig.model_validate({"fleet": {"enabled": True, "cell_m": 10.0}})
    with pytest.raises(ValueError, match="fleet's key level"):
        CoreConfig.model_validate({"vehicle": {"id": "cell"}, "fleet": {"enabled": True}})


def test_the_shipped_fleets_load_and_forest_50_is_what_its_generator_writes() -> None:
    names = sorted(p.stem for p in FLEETS.glob("*.toml"))
    assert names == ["corridor-head-on", "crossing-columns", "forest-50", "swap-5", "swap-8"]
    for name in names:
        scenario, _ = load_any(FLEETS / f"{name}.toml")
        assert isinstance(scenario, FleetScenario)
    shipped, _ = load_any(FLEETS / "forest-50.toml")
    generated = over_forest(50, 1)
    assert isinstance(shipped, FleetScenario)
    assert shipped.vehicles == generated.vehicles
    assert shipped.obstacles == generated.obstacles
    with pytest.raises(ScenarioError, match="a fleet"):
        load(FLEETS / "swap-8.toml")


def test_vehicles_that_overlap_or_share_an_id_are_refused(tmp_path: Path) -> None:
    base = 'name = "x"\ntime_limit_s = 10\n[vehicle]\naltitude_m = 5.0\n'
    two = '[[vehicles]]\nid = "a"\nstart = [0, 0]\ngoal = [10, 0]\n'
    for second, why in (
        ('[[vehicles]]\nid = "a"\nstart = [5, 5]\ngoal = [9, 9]\n', "used twice"),
        ('[[vehicles]]\nid = "b"\nstart = [0.5, 0]\ngoal = [9, 9]\n', "overlap at their start"),
    ):
        path = tmp_path / "fleet.toml"
        path.write_text(base + two + second)
        with pytest.raises(ScenarioError, match=why):
            load_any(path)


HEAD_ON_TOML = (
    'name = "head-on"\ntime_limit_s = 40\n[vehicle]\naltitude_m = 5.0\n'
    '[[vehicles]]\nid = "a"\nstart = [0.0, 0.0]\ngoal = [20.0, 0.0]\n'
    '[[vehicles]]\nid = "b"\nstart = [20.0, 0.0]\ngoal = [0.0, 0.0]\n'
)
"""Two vehicles swapping ends, as a file gives them to ``companion sim``."""
HEAD_ON = FleetScenario.model_validate(
    {
        "name": "head-on",
        "time_limit_s": 40,
        "vehicle": {"altitude_m": 5.0, "radius_m": 0.4, "max_speed_mps": 2.5},
        "vehicles": [
            {"id": "a", "start": [0.0, 0.0], "goal": [20.0, 0.0]},
            {"id": "b", "start": [20.0, 0.0], "goal": [0.0, 0.0]},
        ],
    }
)


def test_a_contact_is_counted_once_until_the_pair_parts() -> None:
    """The one judge of lockstep and real time: closer than the sum of radii is a contact,
    the same pair again only after it has parted."""
    judge = fleet.Separations(np.array([0.5, 0.5, 0.5]), ["a", "b", "c"])
    far = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    near = np.array([[0.0, 0.0], [0.9, 0.0], [0.0, 5.0]])  # a-b 0.1 m inside
    for t, positions in enumerate([far, near, near, far, near]):
        judge.judge(float(t), positions)
    assert judge.contacts == [(1.0, "a", "b"), (4.0, "a", "b")]
    assert judge.closest_m == pytest.approx(-0.1)


def test_a_vehicle_hears_the_others_in_the_three_by_three_cells_round_its_own() -> None:
    heard = fleet.Neighbourhoods(cell_m=30.0)
    heard.judge(0.0, np.array([[1.0, 1.0], [59.0, -29.0], [61.0, 1.0]]))  # cells 0, (1, -1), 2
    heard.judge(0.05, np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]))  # too soon: not counted
    heard.judge(0.1, np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]))  # all in one cell
    assert heard.counted is not None
    assert heard.counted.tolist() == [3.0, 4.0, 3.0]
    assert heard.mean == pytest.approx(10.0 / 3.0 / 2.0)


@pytest.mark.own_clock
def test_two_vehicles_head_on_pass_each_other_when_they_share_the_sky() -> None:
    flown = fleet.fly(HEAD_ON, Path("."), "realistic")
    summary = fleet.summarize_fleet(flown, "realistic")
    assert summary.reached == 2
    assert summary.contacts == 0
    assert summary.closest_m > 0.0
    assert summary.longest_stall_s < 5.0
    assert summary.received_per_vehicle_hz > 5.0  # each heard the other
    assert summary.neighbours_per_vehicle == pytest.approx(1.0)  # 20 m apart: always in range


@pytest.mark.own_clock
def test_two_vehicles_head_on_collide_when_they_share_nothing() -> None:
    flown = fleet.fly(HEAD_ON, Path("."), "realistic", cooperative=False)
    assert fleet.summarize_fleet(flown, "realistic").contacts >= 1


@pytest.mark.own_clock
def test_companion_sim_flies_a_fleet_file_in_lockstep_with_its_summary_and_picture(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from companion.cli import main

    path = tmp_path / "head-on.toml"
    path.write_text(HEAD_ON_TOML)
    picture = tmp_path / "fleet.png"
    assert (
        main(["sim", "--scenario", str(path), "--lockstep", "--json", "--plot", str(picture)]) == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["vehicles"] == 2
    assert summary["reached"] == 2
    assert summary["contacts"] == 0
    assert picture.read_bytes().startswith(b"\x89PNG")
    assert main(["sim", "--scenario", str(path), "--view"]) == 2
    assert "--view is for one vehicle" in capsys.readouterr().err


REAL_TIME_FLEET = pytest.mark.xdist_group("real-time fleet")  # instances 18-19, one at a time


@REAL_TIME_FLEET
def test_in_real_time_each_vehicle_its_own_companion_through_two_routers_one_killed(
    tmp_path: Path,
) -> None:
    picture = tmp_path / "fleet.png"
    outcome = fleet_realtime.fly(
        HEAD_ON, Path("."), first_instance=18, kill_router_after_s=3.0, picture=picture
    )
    assert picture.read_bytes().startswith(b"\x89PNG")  # the flight drawn, as in lockstep
    assert outcome.router_killed_at_s is not None
    assert outcome.reached == 2
    assert outcome.contacts == 0
    assert outcome.collisions == 0
    assert sorted(outcome.heard) == ["a", "b"]
    assert all(taken > 50 and stale == 0 for taken, stale in outcome.heard.values())


@REAL_TIME_FLEET
def test_a_stop_request_ends_a_real_time_fleet_and_every_process_it_started(
    tmp_path: Path,
) -> None:
    path = tmp_path / "head-on.toml"
    path.write_text(HEAD_ON_TOML)
    args = [COMPANION, "sim", "--scenario", str(path), "--instance", "18"]
    process = from_a_terminal(args, tmp_path)
    try:
        wait_for_line(process, "0/2 finished", 120)  # its routers and companions all up
        started = descendants(process.pid)
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert len(started) == 4, started  # two routers, a companion run for each vehicle
    assert process.returncode == 130, err
    assert "interrupted" in err
    assert not still_running(started, 10)
