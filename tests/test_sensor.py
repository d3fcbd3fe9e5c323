"""The simulated obstacle sensor: what a scan contains, and its reports over real Zenoh."""

from __future__ import annotations

import asyncio
import itertools
import threading
import time

import numpy as np
import pytest
import zenoh

from companion.core.polygon import ConvexPolygon
from companion.core.wire import ObstacleReport
from companion.shell.zenoh_session import ZenohConfig, free_local_port, loopback, open_session
from sim.app import SimOptions, Simulation
from sim.scenario import SensorSpec, load, resolve
from sim.sensor import Sensor
from sim.world import Box, CellMap, Cylinder, Polygon, World
from tests.aio import run

WORLD = World((Cylinder((10.0, 0.0), 1.0, velocity=(0.0, 1.0)), Box((40.0, 0.0), (2.0, 2.0))))


def test_scan_reports_what_is_in_range_with_its_velocity() -> None:
    report = Sensor(WORLD, SensorSpec(range_m=15.0, noise_m=0.0)).scan((0.0, 0.0), 0.0, 2.0, 123.0)
    (seen,) = report.objects  # the box 39 m away is out of range
    assert seen.position_m == pytest.approx((10.0, 2.0))  # moved 2 m east in 2 s
    assert seen.velocity_mps == pytest.approx((0.0, 1.0))
    assert seen.shape == "circle"
    assert seen.size_m == (2.0, 2.0)
    assert (report.stamp_s, report.seq) == (123.0, 0)


def test_scans_repeat_with_the_seed_and_number_themselves() -> None:
    spec = SensorSpec(noise_m=0.3, dropout=0.3, false_alarm_rate=2.0, seed=5)
    a = [Sensor(WORLD, spec).scan((0.0, 0.0), 0.0, 0.0, 0.0) for _ in range(2)]
    assert a[0] == a[1]
    sensor = Sensor(WORLD, spec)
    assert [sensor.scan((0.0, 0.0), 0.0, 0.0, 0.0).seq for _ in range(3)] == [0, 1, 2]


def test_noise_dropout_and_false_alarms_follow_the_spec() -> None:
    sensor = Sensor(
        World((Cylinder((5.0, 0.0), 0.5),)),
        SensorSpec(noise_m=0.2, dropout=0.25, false_alarm_rate=0.5, seed=1),
    )
    scans = [sensor.scan((0.0, 0.0), 0.0, 0.0, 0.0) for _ in range(2000)]
    real = [o for s in scans for o in s.objects if o.size_m == (1.0, 1.0)]
    false = [o for s in scans for o in s.objects if o.size_m != (1.0, 1.0)]
    assert len(real) / 2000 == pytest.approx(0.75, abs=0.03)
    assert len(false) / 2000 == pytest.approx(0.5, abs=0.05)
    north = np.array([o.position_m[0] for o in real])
    assert north.mean() == pytest.approx(5.0, abs=0.02)
    assert north.std() == pytest.approx(0.2, rel=0.1)


def test_map_cells_come_as_surface_points_within_range_and_budget() -> None:
    blocked = np.zeros((40, 40), dtype=np.bool_)
    blocked[20, :] = True  # a wall along east at north 20..21
    sensor = Sensor(
        World((), CellMap(blocked, 1.0)), SensorSpec(range_m=10.0, noise_m=0.0, max_points=5)
    )
    report = sensor.scan((15.0, 20.0), 0.0, 0.0, 0.0)
    assert len(report.points_m) == 5
    for n, e in report.points_m:
        assert n in (20.0, 21.0)  # on the wall's faces, not inside it
        assert np.hypot(n - 15.0, e - 20.0) <= 10.0


def test_field_of_view_is_centred_on_the_heading() -> None:
    world = World((Cylinder((10.0, 0.0), 0.5), Cylinder((-10.0, 0.0), 0.5)))
    report = Sensor(world, SensorSpec(fov_deg=90.0, noise_m=0.0)).scan((0.0, 0.0), 0.0, 0.0, 0.0)
    assert [o.position_m for o in report.objects] == [(10.0, 0.0)]


def test_map_points_behind_the_field_of_view_are_not_reported() -> None:
    blocked = np.zeros((40, 40), dtype=np.bool_)
    blocked[[10, 20], :] = True  # a wall ahead (north 20) and one behind (north 10..11)
    spec = SensorSpec(range_m=8.0, noise_m=0.0, fov_deg=90.0, max_points=1000)
    report = Sensor(World((), CellMap(blocked, 1.0)), spec).scan((15.0, 20.0), 0.0, 0.0, 0.0)
    bearings = [np.degrees(np.arctan2(e - 20.0, n - 15.0)) for n, e in report.points_m]
    assert report.points_m
    assert {n for n, _ in report.points_m} == {20.0, 21.0}  # the wall ahead's faces only
    assert max(np.abs(bearings)) <= 45.0


def test_a_payload_is_the_json_of_the_report_its_scan_makes() -> None:
    """The bytes the sensor sends, written from its fields, are its report's JSON: every kind
    of shape, moving and still, a polygon, false alarms, wall points, dropouts and int stamps."""
    blocked = np.zeros((40, 40), dtype=np.bool_)
    blocked[20, :] = True
    world = World(
        (
            *WORLD.shapes,
            Cylinder((3.0, 4.0), 0.7),
            Box((-6.0, 2.0), (1.0, 3.0), velocity=(0.5, -0.5)),
            Polygon(ConvexPolygon.from_vertices([(8.0, 8.0), (10.0, 8.0), (9.0, 11.0)])),
        ),
        CellMap(blocked, 1.0),
    )
    spec = SensorSpec(noise_m=0.3, dropout=0.2, false_alarm_rate=1.0, max_points=30, seed=9)
    scans, payloads = Sensor(world, spec), Sensor(world, spec)
    for k in range(200):
        position, yaw = (15.0 - k % 30, 20.0 - k % 17), 0.1 * k
        want = scans.scan(position, yaw, 0.05 * k, k).to_json()
        assert payloads.payload(position, yaw, 0.05 * k, k) == want


def test_reports_arrive_over_zenoh_well_formed_stamped_and_at_rate() -> None:
    port = free_local_port()
    scenario, world = load(resolve("forest"))
    options = SimOptions(instance=6, zenoh=ZenohConfig(listen=[loopback(port)]))
    received: list[tuple[float, bytes]] = []
    enough = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        received.append((time.monotonic(), sample.payload.to_bytes()))
        if len(received) >= 21:
            enough.set()

    async def listen() -> None:
        async with Simulation(options, scenario, world) as sim:
            loop = asyncio.get_running_loop()
            session = await loop.run_in_executor(
                None, open_session, ZenohConfig(connect=[loopback(port)])
            )
            subscriber = session.declare_subscriber(sim.key, on_sample)
            try:
                assert await loop.run_in_executor(None, enough.wait, 10.0)
            finally:
                subscriber.undeclare()
                session.close()

    run(listen(), timeout=30)
    reports = [ObstacleReport.model_validate_json(payload) for _, payload in received]
    seqs = [r.seq for r in reports]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    stamps = [r.stamp_s for r in reports]
    assert all(b > a for a, b in itertools.pairwise(stamps))
    assert abs(stamps[-1] - time.time()) < 2.0
    span = received[-1][0] - received[0][0]
    assert (len(received) - 1) / span == pytest.approx(scenario.sensor.rate_hz, rel=0.1)
    assert all(r.source == "sim-sensor" and r.frame == "local_ned" for r in reports)
    assert any(r.objects for r in reports)
