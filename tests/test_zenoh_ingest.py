"""Obstacle reports over real Zenoh (127.0.0.1) into ingest and the tracker."""

from __future__ import annotations

import asyncio
import json
import threading
import time
from collections.abc import Callable

import pytest
import zenoh

from companion.core.ingest import REASONS, ROS_REASONS, Ingest
from companion.core.perception import Perception
from companion.core.tracker import Tracker
from companion.core.wire import DetectedObject, ObstacleReport
from companion.shell.zenoh_link import Keys, ZenohLink
from companion.shell.zenoh_session import free_local_port, open_session
from tests.aio import condition, run
from tests.zenoh_helpers import client_config, router_config, session

KEYS = Keys("fleet", "drone0")
BLOCK = zenoh.CongestionControl.BLOCK
"""Test puts wait for room instead of being dropped: under load Zenoh's default (DROP) may
discard a report, most readily a fragmented 300 KB one, and these tests are about what ingest
does with every report, not about what a busy link loses."""


def good(source: str, seq: int, n: float = 5.0) -> bytes:
    obj = DetectedObject(position_m=(n, 1.0), size_m=(1.0, 1.0))
    return ObstacleReport(source=source, seq=seq, stamp_s=time.time(), objects=(obj,)).to_json()


async def companion(port: int) -> tuple[ZenohLink, Perception]:
    """The companion's side: a client link whose samples feed ingest and the tracker."""
    link = await ZenohLink.open(client_config(port), KEYS)
    perception = Perception(Ingest(), Tracker())

    def deliver(items: list[tuple[str, bytes, float]]) -> None:
        perception.take([(Keys.last(k), p, at) for k, p, at, _ in items], time.time())

    link.subscribe(KEYS.obstacles, deliver)

    def liveliness(key: str, alive: bool) -> None:
        if not alive:
            perception.drop_source(Keys.last(key))

    link.watch_liveliness(KEYS.obstacles, liveliness)
    return link, perception


class Putter:
    """Puts ``make(seq)`` on ``key`` every ``period`` seconds; ``sent`` counts the puts."""

    def __init__(
        self, zs: zenoh.Session, key: str, make: Callable[[int], bytes], period: float
    ) -> None:
        self.sent = 0

        async def loop() -> None:
            while True:
                zs.put(key, make(self.sent), congestion_control=BLOCK)
                self.sent += 1
                await asyncio.sleep(period)

        self.task = asyncio.create_task(loop())


def test_reports_from_another_session_reach_the_tracker() -> None:
    port = free_local_port()

    async def flow() -> None:
        with session(router_config(port)), session(client_config(port)) as sensor:
            link, perception = await companion(port)
            try:
                putter = Putter(
                    sensor, KEYS.obstacles_from("lidar"), lambda k: good("lidar", k), 0.05
                )
                await condition(lambda: any(t.confirmed for t in perception.tracker.tracks), 10)
                putter.task.cancel()
                (track,) = perception.tracker.estimates(time.time())
                assert track.position_m == pytest.approx((5.0, 1.0), abs=1e-6)
                assert track.sources == ("lidar",)
                assert perception.ingest.sources["lidar"].received >= 3
            finally:
                await link.close()

    run(flow(), timeout=30)


def bad_payloads(source: str) -> dict[str, bytes]:
    now = time.time()
    base = json.loads(good(source, 1000))

    def variant(**changes: object) -> bytes:
        return json.dumps(base | changes).encode()

    return {
        "too_large": b"{" + b" " * 300_000 + b"}",
        "invalid_json": b"{not json",
        "not_finite": variant(stamp_s=float("nan")),
        "schema": variant(seq="seven"),
        "too_many": variant(objects=[{"position_m": [1.0, 0.0], "size_m": [1.0, 1.0]}] * 300),
        "source_mismatch": variant(source="someone-else"),
        "implausible": variant(objects=[{"position_m": [1e7, 0.0], "size_m": [1.0, 1.0]}]),
        "stale": variant(stamp_s=now - 60.0),
        "future": variant(stamp_s=now + 60.0),
        "seq_regress": variant(seq=0),  # after seq 1000 has been accepted
    }


def test_every_kind_of_bad_input_is_rejected_while_good_reports_flow() -> None:
    port = free_local_port()

    async def hostile() -> None:
        with session(router_config(port)), session(client_config(port)) as sensors:
            link, perception = await companion(port)
            ingest = perception.ingest
            try:
                flowing = Putter(
                    sensors, KEYS.obstacles_from("good"), lambda k: good("good", k), 0.02
                )
                await condition(lambda: "good" in ingest.sources, 10)
                bad_key = KEYS.obstacles_from("bad")
                accepted = good("bad", 1000)  # sets the last seq
                sensors.put(bad_key, accepted, congestion_control=BLOCK)
                await condition(lambda: "bad" in ingest.sources, 5)
                payloads = bad_payloads("bad")
                for reason, payload in payloads.items():
                    sensors.put(bad_key, payload, congestion_control=BLOCK)
                    await condition(lambda r=reason: ingest.rejected[(r, "bad")] == 1, 5)
                before = ingest.sources["good"].received
                await condition(lambda: ingest.sources["good"].received >= before + 10, 5)
                flowing.task.cancel()
                # no_pose, unknown_source and too_many_sources need other configs (see
                # test_companion.py and test_hostile_inputs.py), and the ROS 2 reasons ROS
                # messages (test_ros_ingest.py)
                assert set(payloads) == set(REASONS) - {
                    "no_pose",
                    "unknown_source",
                    "too_many_sources",
                    *ROS_REASONS,
                }
                assert not any(src == "good" for _, src in ingest.rejected)
                status = perception.status(time.time())
                assert status["rejected"] == dict.fromkeys(payloads, 1)
                assert status["sources"]["good"]["loss_rate"] == 0.0
            finally:
                await link.close()

    run(hostile(), timeout=60)


def test_a_source_whose_liveliness_token_goes_is_dropped_at_once() -> None:
    port = free_local_port()

    async def vanish() -> None:
        with session(router_config(port)):
            link, perception = await companion(port)
            try:
                sensor = open_session(client_config(port))
                key = KEYS.obstacles_from("radar")
                token = sensor.liveliness().declare_token(key)
                for seq in range(3):
                    sensor.put(key, good("radar", seq), congestion_control=BLOCK)
                await condition(lambda: len(perception.tracker.tracks) == 1, 10)
                token.undeclare()
                await condition(lambda: not perception.tracker.tracks, 2)
                assert "radar" not in perception.ingest.sources
                sensor.close()
            finally:
                await link.close()

    run(vanish(), timeout=30)


def test_a_router_restarted_mid_stream_is_survived() -> None:
    port = free_local_port()

    async def restart() -> None:
        router = open_session(router_config(port))
        link, perception = await companion(port)
        sensor = open_session(client_config(port))
        health = perception.ingest.sources
        try:
            flowing = Putter(sensor, KEYS.obstacles_from("lidar"), lambda k: good("lidar", k), 0.02)
            await condition(lambda: health.get("lidar") is not None, 10)
            router.close()
            down_at = flowing.sent
            await condition(lambda: flowing.sent >= down_at + 10, 5)  # put into the void
            stalled = health["lidar"].received
            router = open_session(router_config(port))
            await condition(lambda: health["lidar"].received > stalled + 20, 15)
            flowing.task.cancel()
            assert health["lidar"].lost > 0  # reports put while the router was down are gone...
            assert health["lidar"].loss_rate < 0.5  # ...and the gap is measured, not hidden
        finally:
            sensor.close()
            await link.close()
            router.close()

    run(restart(), timeout=60)


def test_status_is_answered_as_a_query() -> None:
    port = free_local_port()

    async def ask() -> None:
        with session(router_config(port)), session(client_config(port)) as other:
            link, perception = await companion(port)
            try:
                body = lambda: json.dumps(perception.status(time.time())).encode()  # noqa: E731
                link.answer(KEYS.status, body, "companion.status/1")
                loop = asyncio.get_running_loop()
                replies: list[zenoh.Reply] = []

                async def asked() -> bool:  # the queryable needs a moment to reach the router
                    replies.extend(
                        await loop.run_in_executor(
                            None, lambda: list(other.get(KEYS.status, timeout=1.0))
                        )
                    )
                    return bool(replies)

                async with asyncio.timeout(10):
                    while not await asked():
                        pass
                assert json.loads(replies[0].ok.payload.to_bytes())["tracks"] == 0
                assert str(replies[0].ok.encoding) == "application/json;companion.status/1"
            finally:
                await link.close()

    run(ask(), timeout=30)


def _mapped_pools() -> set[str]:
    """The Zenoh shared-memory segments this process has mapped."""
    with open("/proc/self/maps") as maps:
        return {line.split()[-1] for line in maps if line.rstrip().endswith(".zenoh")}


def test_our_large_payloads_make_no_shared_memory_pool_mid_flight() -> None:
    """A 4 kB put between our sessions arrives by copy: Zenoh's default would make a 16 MB
    pool on the first payload of 3 kB or more (the soak saw it as a step in the third minute,
    when the daemon's status grew past 3 kB)."""
    port = free_local_port()
    got: list[int] = []
    arrived = threading.Event()

    def take(sample: zenoh.Sample) -> None:
        got.append(len(sample.payload.to_bytes()))
        arrived.set()

    with session(router_config(port)) as router, session(client_config(port)) as client:
        subscriber = client.declare_subscriber("soak/large", take)
        before = _mapped_pools()
        deadline = time.monotonic() + 10.0
        while not arrived.is_set() and time.monotonic() < deadline:
            router.put("soak/large", b"x" * 4000)  # again until the subscription has reached it
            arrived.wait(0.2)
        subscriber.undeclare()
        assert got[:1] == [4000]
        assert _mapped_pools() - before == set()  # earlier tests' pools may unmap meanwhile
