"""The daemon shell against in-memory fakes of its ports: fast tests of its own behaviour."""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import threading
import time
from collections.abc import AsyncIterator
from typing import Any

import numpy as np
import pytest

from companion.core.mission import Action, Mode
from companion.core.types import Setpoint
from companion.core.wire import DetectedObject, ObstacleReport
from companion.errors import LinkError
from companion.shell.config import CompanionConfig
from companion.shell.daemon import Daemon, started_pool
from tests.aio import condition, run
from tests.fakes import FakeBus, FakeVehicle, sensor

FAST = {
    "vehicle": {"auto_arm": True, "altitude_m": 3.0},
    "control": {
        "rate_hz": 100.0,
        "stall_s": 0.1,
        "status_period_s": 0.05,
        "offboard_warmup_s": 0.05,
    },
    "mission": {"goal": [30.0, 0.0]},
}


class Flight:
    def __init__(self, daemon: Daemon, vehicle: FakeVehicle, bus: FakeBus) -> None:
        self.daemon, self.vehicle, self.bus = daemon, vehicle, bus

    @property
    def mode(self) -> Mode:
        return self.daemon.core.mission.mode

    def command(self, name: str, body: Any = None) -> None:
        key = f"{self.daemon.keys.prefix}/{self.daemon.keys.vehicle}/cmd/gcs/{name}"
        self.bus.put(key, json.dumps(body or {}).encode())

    def performed(self) -> list[Action]:
        return [r.action for r in self.vehicle.performed]


@contextlib.asynccontextmanager
async def flight(vehicle: FakeVehicle | None = None, **sections: Any) -> AsyncIterator[Flight]:
    data = {name: FAST.get(name, {}) | sections.get(name, {}) for name in FAST | sections}
    daemon = Daemon(CompanionConfig.model_validate(data))
    vehicle, bus = vehicle or FakeVehicle(), FakeBus()
    task = asyncio.create_task(daemon.run(vehicle, bus))
    feed = asyncio.create_task(sensor(bus, daemon.keys.obstacles_from("lidar")))
    try:
        yield Flight(daemon, vehicle, bus)
    finally:
        feed.cancel()
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


async def navigating(f: Flight) -> None:
    """Until the daemon navigates with the autopilot in OFFBOARD."""
    await condition(
        lambda: f.mode == Mode.NAVIGATING and f.vehicle.telemetry.flight_mode == "OFFBOARD", 2.0
    )


def test_it_arms_takes_off_and_asks_for_offboard_after_streaming_the_warmup() -> None:
    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            assert f.performed() == [Action.ARM, Action.TAKEOFF, Action.START_OFFBOARD]
            takeoff = f.vehicle.performed[1]
            assert takeoff.altitude_m == 3.0
            assert f.vehicle.telemetry.flight_mode == "OFFBOARD"
            assert all(s.finite() for s in f.vehicle.sent)
            assert f.vehicle.sent[-1].velocity[0] > 0  # towards the goal, north

    run(main(), timeout=10)


def test_offboard_is_asked_only_after_the_warmup_of_streaming() -> None:
    async def main() -> None:
        vehicle = FakeVehicle()
        async with flight(vehicle, control={"offboard_warmup_s": 0.3}) as f:
            await condition(lambda: Action.START_OFFBOARD in f.performed(), 2.0)
            asked = vehicle.performed_at[f.performed().index(Action.START_OFFBOARD)]
            assert asked - vehicle.first_sent_at >= 0.3 - 0.011  # within a tick of the warm-up
            assert len(vehicle.sent) >= 20  # streamed at 100 Hz before asking

    run(main(), timeout=10)


def test_a_land_command_from_the_network_lands_and_is_acknowledged() -> None:
    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            f.command("land")
            await condition(lambda: Action.LAND in f.performed(), 1.0)
            await condition(lambda: f.mode == Mode.LANDED, 1.0)  # the fake lands at once
            assert f.daemon.core.mission.reason == "landed and disarmed"
            acks = f.daemon.status()["commands"]
            assert acks[-1]["command"] == "land"
            assert acks[-1]["accepted"]

    run(main(), timeout=10)


def test_a_malformed_goal_is_refused_counted_and_the_flight_goes_on() -> None:
    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            f.command("goal", {"position": ["north", 3]})
            f.command("warp")
            await condition(lambda: f.daemon.core.counters["commands_rejected"] == 2, 1.0)
            sent = len(f.vehicle.sent)
            await condition(lambda: len(f.vehicle.sent) > sent + 5, 1.0)
            assert f.mode == Mode.NAVIGATING
            assert [a["accepted"] for a in f.daemon.status()["commands"]] == [False, False]

    run(main(), timeout=10)


@pytest.mark.parametrize("warm", [True, False], ids=["in-offboard", "during-the-warmup"])
def test_the_link_lost_and_regained_in_flight_waits_then_holds(warm: bool) -> None:
    async def main() -> None:
        async with flight(control={"offboard_warmup_s": 0.05 if warm else 5.0}) as f:
            await condition(lambda: f.mode == Mode.NAVIGATING and bool(f.vehicle.sent), 2.0)
            if warm:
                await navigating(f)
            f.vehicle.set(connected=False)
            await condition(lambda: f.mode == Mode.WAITING_FOR_LINK, 1.0)
            sent = len(f.vehicle.sent)
            f.vehicle.set(connected=True)
            await condition(lambda: f.mode == Mode.HOLDING, 1.0)
            assert f.daemon.core.mission.reason == "link regained in flight"
            assert len(f.vehicle.sent) == sent  # no setpoints while lost or holding

    run(main(), timeout=10)


def test_a_refused_offboard_request_is_counted_and_asked_again() -> None:
    async def main() -> None:
        vehicle = FakeVehicle()
        vehicle.refuse.add(Action.START_OFFBOARD)
        async with flight(vehicle) as f:
            await condition(lambda: f.performed().count(Action.START_OFFBOARD) >= 2, 2.0)
            assert f.daemon.core.counters["action_failed"] >= 1
            assert f.mode == Mode.NAVIGATING  # still streaming, still asking

    run(main(), timeout=10)


def test_an_unexpected_error_in_an_action_ends_the_daemon_instead_of_vanishing() -> None:
    async def main() -> None:
        vehicle = FakeVehicle()
        vehicle.explode.add(Action.ARM)
        daemon = Daemon(CompanionConfig.model_validate(FAST))
        bus = FakeBus()
        feed = asyncio.create_task(sensor(bus, daemon.keys.obstacles_from("lidar")))
        with pytest.raises(ExceptionGroup) as raised:
            await asyncio.wait_for(daemon.run(vehicle, bus), 2.0)
        feed.cancel()
        assert raised.group_contains(RuntimeError, match="adapter bug during arm")

    run(main(), timeout=10)


def test_a_stalled_loop_gets_a_brake_from_the_guard() -> None:
    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            assert np.linalg.norm(f.vehicle.sent[-1].velocity) > 0
            blocked = threading.Event()

            def hang() -> None:  # the fault: the loop blocked for three stall periods
                blocked.wait(3 * f.daemon.config.control.stall_s)

            asyncio.get_running_loop().call_soon(hang)
            await asyncio.sleep(0)  # let the loop run the hang
            assert len(f.vehicle.braked) == 1
            (brake,) = f.vehicle.braked
            assert np.all(brake.velocity == 0)
            assert f.daemon.counters["stall_brakes"] == 1

    run(main(), timeout=10)


def test_status_answers_before_the_daemon_runs() -> None:
    daemon = Daemon(CompanionConfig())
    status = daemon.status()
    assert status["state"] == "waiting_for_link"
    assert status["shell"]["dropped_samples"] == 0


def test_status_and_tracks_are_published_with_the_shells_figures() -> None:
    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            await condition(lambda: any(k.endswith("/status") for k, _ in f.bus.published), 1.0)
            key, payload = next(p for p in reversed(f.bus.published) if p[0].endswith("/status"))
            status = json.loads(payload)
            assert key == "fleet/drone0/status"
            assert {"loop", "shell", "perception", "counters"} <= set(status)
            assert any(k == "fleet/drone0/tracks" for k, _ in f.bus.published)
            reply = json.loads(f.bus.answers["fleet/drone0/status"]())
            assert reply["state"] == "navigating"

    run(main(), timeout=10)


def test_state_and_tracks_are_stamped_framed_and_name_their_schema() -> None:
    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            seen = DetectedObject(position_m=(8.0, 0.5), size_m=(1.0, 1.0))
            for seq in range(3):
                radar = ObstacleReport(
                    source="radar", seq=seq, stamp_s=time.time(), objects=(seen,)
                )
                f.bus.put("fleet/drone0/obstacles/radar", radar.to_json())

            def last(topic: str) -> dict[str, Any]:
                key = f"fleet/drone0/{topic}"
                return json.loads(next(p for k, p in reversed(f.bus.published) if k == key))

            await condition(lambda: last("state")["state"] == "navigating", 1.0)
            state = last("state")
            assert state["schema"] == "companion.state/1"
            assert state["frame"] == "local_ned"
            assert state["setpoint"] is not None
            assert len(state["position_m"]) == 3
            assert math.isfinite(state["stamp_s"])
            await condition(lambda: last("tracks")["tracks"], 2.0)
            tracks = last("tracks")
            assert tracks["schema"] == "companion.tracks/1"
            (track,) = tracks["tracks"]
            assert track["position_m"] == pytest.approx((8.0, 0.5), abs=0.2)
            assert track["sources"] == ["radar"]
            (a, b), (c, d) = track["covariance_m2"]
            assert min(a, d) > 0
            assert b == c

    run(main(), timeout=10)


def test_shutdown_ends_the_stall_guard_thread() -> None:
    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            assert any(t.name == "stall-guard" for t in threading.enumerate())
        assert not any(t.name == "stall-guard" for t in threading.enumerate())

    run(main(), timeout=10)


def test_stopping_mid_flight_brakes_and_holds_before_the_daemon_exits() -> None:
    """SIGTERM used to exit in 30-60 ms with the vehicle flying its last setpoint."""

    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            assert np.linalg.norm(f.vehicle.sent[-1].velocity) > 0
        assert f.performed()[-1] == Action.HOLD
        assert np.all(f.vehicle.sent[-1].velocity == 0)

    run(main(), timeout=10)


def test_stopping_while_landing_leaves_the_landing_alone() -> None:
    async def main() -> None:
        vehicle = FakeVehicle()
        async with flight(vehicle) as f:
            await navigating(f)
            vehicle.refuse.add(Action.LAND)  # still landing when the stop comes
            f.command("land")
            await condition(lambda: f.mode == Mode.LANDING, 1.0)
        assert Action.HOLD not in f.performed()

    run(main(), timeout=10)


def test_a_lost_source_is_dropped_from_perception() -> None:
    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            f.bus.liveliness(f.daemon.keys.obstacles_from("radar"), alive=False)
            await condition(lambda: f.daemon.core.counters["sources_dropped"] == 1, 1.0)

    run(main(), timeout=10)


def test_a_brake_that_cannot_go_out_is_logged_not_swallowed(
    caplog: pytest.LogCaptureFixture,
) -> None:
    class Unreachable(FakeVehicle):
        def send_now(self, setpoint: Setpoint) -> None:
            raise LinkError("brake setpoint: link down")

    async def main() -> None:
        async with flight(Unreachable()) as f:
            await navigating(f)
            blocked = threading.Event()
            asyncio.get_running_loop().call_soon(blocked.wait, 3 * f.daemon.config.control.stall_s)
            await asyncio.sleep(0)
        assert "the brake setpoint did not go out: brake setpoint: link down" in caplog.text

    with caplog.at_level(logging.WARNING, logger="companion.shell.daemon"):
        run(main(), timeout=10)


def test_one_hostile_report_or_goal_is_refused_and_the_flight_goes_on() -> None:
    """A huge covariance used to overflow the grid's painting, a goal at 1e308 m the cell
    arithmetic, and deeply nested JSON to raise an uncaught RecursionError: each killed the
    daemon. Each is now one rejection, counted."""
    huge = {
        "source": "lidar",
        "seq": 10**6,
        "stamp_s": 0.0,
        "objects": [
            {"position_m": [5, 0], "size_m": [1, 1], "covariance_m2": [[1e308, 0], [0, 1e308]]}
        ],
    }

    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            key = f.daemon.keys.obstacles_from("lidar")
            f.bus.put(key, json.dumps(huge | {"stamp_s": time.time()}).encode())
            f.bus.put(key, b"[" * 5000)
            f.command("goal", {"position": [1e308, 0]})
            await condition(lambda: f.daemon.core.counters["commands_rejected"] == 1, 1.0)
            sent = len(f.vehicle.sent)
            await condition(lambda: len(f.vehicle.sent) > sent + 5, 1.0)
            rejected = f.daemon.core.perception.ingest.rejected
            assert rejected[("implausible", "lidar")] == 1
            assert rejected[("invalid_json", "lidar")] == 1
            assert "outside the geofence" in f.daemon.status()["commands"][-1]["why"]
            assert f.mode == Mode.NAVIGATING

    run(main(), timeout=10)


def test_state_changes_and_the_obstacles_go_to_the_autopilot_as_mavlink() -> None:
    async def main() -> None:
        async with flight() as f:
            await navigating(f)
            await condition(
                lambda: any(n == "OBSTACLE_DISTANCE" for n, _ in f.vehicle.messages), 1.0
            )
            texts = [m["text"] for n, m in f.vehicle.messages if n == "STATUSTEXT"]
            assert any(t.startswith("companion: state takeoff -> navigating") for t in texts)
            assert all(len(str(t)) <= 50 for t in texts)
            (_, distances), *_ = [m for m in f.vehicle.messages if m[0] == "OBSTACLE_DISTANCE"]
            assert len(distances["distances"]) == 72  # type: ignore[arg-type]

    run(main(), timeout=10)


def test_the_flight_controllers_configured_range_sensors_reach_the_core() -> None:
    async def main() -> None:
        async with flight(mavlink={"sensors": ["DISTANCE_SENSOR"]}) as f:
            await condition(lambda: f.vehicle.deliver is not None, 2.0)
            assert f.vehicle.receiving == ["DISTANCE_SENSOR"]
            assert f.vehicle.deliver is not None
            fields = {"min_distance": 20, "max_distance": 1200, "current_distance": 400,
                      "orientation": 0, "id": 1}  # fmt: skip
            f.vehicle.deliver("DISTANCE_SENSOR", json.dumps(fields).encode(), time.time())

            def heard() -> bool:
                sources = f.daemon.status()["perception"]["sources"]
                return sources.get("autopilot.rangefinder1", {}).get("received") == 1

            await condition(heard, 2.0)

    run(main())


def test_the_pool_for_blocking_calls_has_all_its_threads_before_flight() -> None:
    """Threads are made at start-up, not when calls first overlap mid-flight."""
    pool = started_pool(3)
    try:
        mine = {t for t in threading.enumerate() if t.name.startswith("blocking")}
        assert len(mine) == 3
        gate = threading.Event()
        busy = [pool.submit(gate.wait, 5.0) for _ in range(5)]  # more calls than threads
        assert {t for t in threading.enumerate() if t.name.startswith("blocking")} == mine
        gate.set()
        assert all(f.result(timeout=5.0) for f in busy)
    finally:
        pool.shutdown()


def test_a_scene_is_made_only_on_the_ticks_a_sink_is_due() -> None:
    """A sink with a period gets one scene a period, and the core makes none between (a 5 Hz
    OBSTACLE_DISTANCE made one every tick); a sink without one gets every tick's."""
    now = [0.0]
    config = CompanionConfig.model_validate(FAST | {"mavlink": {"obstacle_distance_hz": 0.0}})
    daemon = Daemon(config, clock=lambda: now[0])
    every: list[object] = []
    seldom: list[object] = []
    vehicle = FakeVehicle()

    async def second(start: float) -> int:
        """Twenty ticks at 20 Hz from ``start``; how many made a scene."""
        made = 0
        for k in range(20):
            now[0] = start + 0.05 * k
            made += (await daemon.tick(vehicle)).scene is not None
        return made

    daemon.show_scenes(seldom.append, 0.2)
    assert run(second(100.0)) == len(seldom) == 5
    daemon.show_scenes(every.append)
    assert run(second(101.0)) == len(every) == 20
    assert len(seldom) == 10


async def _tick_after_put(early: bool, into_period_s: float) -> float:
    """Ticks 0.5 s apart and no sensor but this test: how long after a report put
    ``into_period_s`` after a tick the next tick comes."""
    control = {"rate_hz": 2.0, "stall_s": 1.0, "early_ticks": early}
    daemon = Daemon(CompanionConfig.model_validate({"control": control}))
    bus = FakeBus()
    task = asyncio.create_task(daemon.run(FakeVehicle(), bus))
    try:
        ticks = daemon.stats.ticks
        await condition(lambda: len(ticks) >= 2, 5.0, every=0.001)
        seen = len(ticks)
        await asyncio.sleep(into_period_s)  # pacing the put against the tick, not a wait
        report = ObstacleReport(source="lidar", seq=0, stamp_s=time.time())
        bus.put(daemon.keys.obstacles_from("lidar"), report.to_json())
        put = time.monotonic()
        await condition(lambda: len(ticks) > seen, 1.0, every=0.001)
        return time.monotonic() - put
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


def test_a_report_arriving_between_ticks_brings_the_next_tick_forward_to_it() -> None:
    """``control.early_ticks``: a report put 0.3 s into a 0.5 s period is answered by a tick
    at once, not 0.2 s later on the schedule (the reaction's p99 had been a period + 3 ms)."""
    assert run(_tick_after_put(True, 0.3), timeout=10) < 0.1
    assert run(_tick_after_put(False, 0.3), timeout=10) > 0.15


def test_an_early_tick_comes_no_sooner_than_half_a_period_after_the_last() -> None:
    """A report just after a tick waits for half a period (0.25 s), not the whole."""
    waited = run(_tick_after_put(True, 0.0), timeout=10)
    assert 0.2 < waited < 0.3
