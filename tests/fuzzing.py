"""Fuzzing the parsers a hostile network or a careless operator reaches, for a bounded time.

Hypothesis, not atheris: it is already the project's property-testing tool, runs in-process on
this Python with no instrumented build, and its strategies generate *structured* near-misses
(valid reports with one field wrong, type confusions, huge and tiny numbers, deep nesting) as
well as raw bytes, which is where the findings of issue 17 were; it shrinks what it finds.

Targets: the obstacle-report parser (ingest), the command parser and the whole core stepped
with both (every setpoint finite and inside the governor's limits), and the config parser
(TOML bytes and data), the ROS 2 decoder (CDR scans and clouds with bytes changed, cut
or added), the flight controller's range sensors (DISTANCE_SENSOR and OBSTACLE_DISTANCE
fields of any JSON value), and a fleet's neighbours' state messages. Each must answer with a
value or its own one-line error, never raise.

``pytest tests/test_fuzz.py`` runs it for ``COMPANION_FUZZ_SECONDS`` (default 40, shared by
the targets); ``python -m tests.fuzzing --seconds 600`` runs it longer and prints the figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from companion.core.autopilot_sensors import DistanceSensor, ObstacleDistance
from companion.core.companion import Arrival, Companion, TickInputs
from companion.core.config import CoreConfig
from companion.core.fleet import Fleet, FleetSection, FleetState
from companion.core.ingest import Ingest, Rejection
from companion.core.mission import Mode
from companion.core.ros import LASER_SCAN, POINT_CLOUD, RosSection
from companion.core.section import validate
from companion.core.types import Telemetry
from companion.core.wire import ObstacleReport
from companion.errors import ConfigError
from companion.shell.config import CompanionConfig
from sim.ros_messages import laser_scan, point_cloud, rmw_zenoh_key

NOW = 1_000.0
SOURCE = "lidar"

numbers = st.one_of(
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -0.0, 1e308, -1e308, 5e-324, 2**62, 2**64, 1e19]),
)
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=12))
json_values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=5)
    ),
    max_leaves=25,
)
pairs = st.one_of(st.tuples(numbers, numbers).map(list), json_values)


@st.composite
def objects(draw: st.DrawFn) -> dict[str, Any]:
    obj: dict[str, Any] = {"position_m": draw(pairs), "size_m": draw(pairs)}
    for key, value in (
        ("shape", st.sampled_from(["box", "circle", "blob", 3])),
        ("velocity_mps", pairs),
        ("covariance_m2", st.one_of(st.lists(pairs, max_size=3), json_values)),
        ("sensor_id", st.one_of(st.text(max_size=80), numbers)),
        (draw(st.text(max_size=6)), json_values),
    ):
        if draw(st.booleans()):
            obj[key] = draw(value)
    return obj


@st.composite
def report_payloads(draw: st.DrawFn) -> bytes:
    """A report with some fields right and some wrong, or bytes that are barely JSON."""
    kind = draw(st.integers(0, 9))
    if kind == 0:
        return draw(st.binary(max_size=200))
    if kind == 1:
        depth = draw(st.integers(1, 20_000))
        return draw(st.sampled_from([b"[", b'{"a":'])) * depth
    report: dict[str, Any] = {
        "schema": draw(st.sampled_from(["companion.obstacles/1", "x", 1])),
        "source": draw(st.sampled_from([SOURCE, "other", "", "a" * 70, 7])),
        "seq": draw(st.one_of(st.integers(-5, 2**70), json_values)),
        "stamp_s": draw(st.one_of(st.floats(NOW - 2, NOW + 1), numbers, json_values)),
        "frame": draw(st.sampled_from(["local_ned", "body", "enu"])),
        "objects": draw(st.lists(objects(), max_size=6)),
        "points_m": draw(st.lists(pairs, max_size=6)),
    }
    for key in draw(st.lists(st.sampled_from(sorted(report)), max_size=3, unique=True)):
        del report[key]
    text = json.dumps(report, allow_nan=True)
    return text.encode() if draw(st.booleans()) else text.encode()[: draw(st.integers(0, 400))]


topics = st.one_of(
    st.sampled_from(["gcs/goal", "gcs/land", "gcs/hold", "gcs/resume", "lidar/land", "goal"]),
    st.text(max_size=30),
)
command_payloads = st.one_of(
    st.builds(lambda p: json.dumps({"position": p}, allow_nan=True).encode(), pairs),
    st.builds(lambda v: json.dumps(v, allow_nan=True).encode(), json_values),
    st.binary(max_size=60),
)


def flying(position: tuple[float, float]) -> Telemetry:
    return Telemetry(
        np.array([position[0], position[1], -5.0]),
        np.zeros(3),
        0.0,
        True,
        "OFFBOARD",
        True,
        True,
        True,
        0.0,
    )


def assert_safe(core: Companion, setpoint: Any) -> None:
    """Finite, and within the governor's speed limits."""
    if setpoint is None:
        return
    g = core.config.governor
    assert setpoint.finite()
    assert math.hypot(*setpoint.velocity[:2]) <= g.max_speed_mps + 1e-6
    assert abs(setpoint.velocity[2]) <= g.max_vertical_mps + 1e-6


def check_ingest(payload: bytes) -> None:
    verdict = Ingest().accept(SOURCE, payload, NOW)
    assert isinstance(verdict, ObstacleReport | Rejection)


def check_core(steps: list[tuple[list[bytes], list[tuple[str, bytes]]]]) -> None:
    core = Companion(CoreConfig.model_validate({"mission": {"goal": [20.0, 0.0]}}))
    core.mission = dataclasses.replace(core.mission, mode=Mode.NAVIGATING)
    core.last_data_stamp = NOW  # fresh data: it navigates rather than holds
    for k, (reports, commands) in enumerate(steps):
        now = NOW + 0.05 * k
        inputs = TickInputs(
            flying((0.05 * k, 0.0)),
            [Arrival(SOURCE, p, now) for p in reports],
            [Arrival(t, p, now) for t, p in commands],
        )
        assert_safe(core, core.step(inputs, now).setpoint)


ROS = RosSection.model_validate(
    {
        "sensors": [
            {"name": "scan", "topic": "/scan", "type": LASER_SCAN, "frame_id": "laser"},
            {"name": "cloud", "topic": "/points", "type": POINT_CLOUD, "keys": "bridge",
             "frame_id": "laser"},
        ]
    }
)  # fmt: skip
SCAN_KEY = rmw_zenoh_key("/scan", LASER_SCAN)


@st.composite
def ros_messages(draw: st.DrawFn) -> tuple[str, bytes, str, bytes | None]:
    """A valid scan or cloud, then bytes changed, cut or added; a random attachment."""
    if draw(st.booleans()):
        ranges = draw(st.lists(st.floats(width=32), min_size=1, max_size=40))
        source, key = "scan", SCAN_KEY
        payload = bytearray(laser_scan(np.array(ranges, dtype=np.float64), NOW))
    else:
        n = draw(st.integers(0, 30))
        source, key = "cloud", "points"
        payload = bytearray(point_cloud(np.full((n, 3), 1.0), NOW, "laser"))
    for at, value in draw(
        st.lists(st.tuples(st.integers(0, 400), st.integers(0, 255)), max_size=6)
    ):
        if at < len(payload):
            payload[at] = value
    cut = draw(st.integers(0, len(payload)))
    payload = payload[:cut] + draw(st.binary(max_size=16))
    extra = draw(st.one_of(st.none(), st.binary(max_size=40)))
    return source, bytes(payload), key, extra


def check_ros(message: tuple[str, bytes, str, bytes | None]) -> None:
    source, payload, key, extra = message
    verdict = Ingest(pose_at=lambda t: (0.0, 0.0, 0.0), ros=ROS).accept(
        source, payload, NOW, key, extra
    )
    assert isinstance(verdict, ObstacleReport | Rejection)


MAVLINK_FIELDS = sorted({*DistanceSensor.model_fields, *ObstacleDistance.model_fields})


@st.composite
def autopilot_messages(draw: st.DrawFn) -> tuple[str, bytes]:
    """DISTANCE_SENSOR or OBSTACLE_DISTANCE fields as MAVSDK hands them over: any of the
    fields with any JSON value (sometimes a plausible one), or bytes that are not JSON."""
    message = draw(st.sampled_from(["DISTANCE_SENSOR", "OBSTACLE_DISTANCE", "HEARTBEAT"]))
    plausible = st.one_of(
        st.integers(0, 65535), st.lists(st.integers(0, 65535), min_size=72, max_size=72)
    )
    fields = draw(
        st.dictionaries(st.sampled_from(MAVLINK_FIELDS), st.one_of(plausible, json_values))
    )
    payload = json.dumps(fields).encode() if draw(st.booleans()) else draw(st.binary(max_size=64))
    return f"mavlink/{message}", payload


def check_autopilot(message: tuple[str, bytes]) -> None:
    key, payload = message
    verdict = Ingest(pose_at=lambda t: (0.0, 0.0, 0.3)).accept("autopilot", payload, NOW, key)
    assert verdict is None or isinstance(verdict, ObstacleReport | Rejection)


FLEET_FIELDS = sorted({*FleetState.model_fields, "schema"} - {"schema_name"})


@st.composite
def fleet_messages(draw: st.DrawFn) -> tuple[str, bytes]:
    """A neighbour's state on a fleet key (or a key that is almost one): its fields with any
    JSON value, sometimes plausible ones, or bytes that are not JSON."""
    vehicle = draw(st.sampled_from(["b", "c", "a", "", "b/c", "*"]))
    i, j = draw(st.integers(-2, 2)), draw(st.integers(-2, 2))
    key = draw(st.sampled_from([f"fleet/cell/{i}/{j}/{vehicle}/state", f"fleet/{vehicle}/state"]))
    plausible = st.one_of(
        st.just([1.0, 2.0]),
        st.just("companion.fleet_state/1"),
        st.lists(st.tuples(numbers, numbers, numbers).map(list), max_size=40),
    )
    fields = draw(st.dictionaries(st.sampled_from(FLEET_FIELDS), st.one_of(plausible, json_values)))
    payload = json.dumps(fields).encode() if draw(st.booleans()) else draw(st.binary(max_size=64))
    return key, payload


def check_fleet(messages: list[tuple[str, bytes]]) -> None:
    """Each message taken or refused with a reason; the neighbours' tracks always finite."""
    fleet = Fleet(FleetSection(enabled=True, max_neighbours=2), "b", "fleet")
    for key, payload in messages:
        verdict = fleet.take(key, payload, NOW)
        assert verdict is None or isinstance(verdict, str)
    for track in fleet.tracks(NOW + 0.2, (0.0, 0.0), 30.0):
        assert all(math.isfinite(v) for v in (*track.position_m, *track.size_m))
        assert track.sweep_m is not None
        assert all(math.isfinite(v) for v in track.sweep_m)


config_values = st.dictionaries(
    st.sampled_from(["vehicle", "control", "grid", "mavlink", "zenoh", "mission", "ingest", "x"]),
    st.dictionaries(st.text(max_size=14), json_values, max_size=4),
    max_size=4,
)


def check_config(data: dict[str, Any]) -> None:
    error = ""
    try:
        validate(CompanionConfig, data, "fuzz")
    except ConfigError as exc:
        error = str(exc)
    assert "\n" not in error  # one line


TARGETS: dict[str, tuple[Callable[..., None], st.SearchStrategy[Any]]] = {
    "reports": (check_ingest, report_payloads()),
    "core": (
        check_core,
        st.lists(
            st.tuples(
                st.lists(report_payloads(), max_size=3),
                st.lists(st.tuples(topics, command_payloads), max_size=3),
            ),
            min_size=1,
            max_size=4,
        ),
    ),
    "config": (check_config, config_values),
    "ros": (check_ros, ros_messages()),
    "autopilot": (check_autopilot, autopilot_messages()),
    "fleet": (check_fleet, st.lists(fleet_messages(), min_size=1, max_size=4)),
}


def fuzz(name: str, seconds: float, batch: int = 50) -> int:
    """Run target ``name`` for about ``seconds``; the number of examples tried. A failure
    raises, shrunk, as a test failure would."""
    check, strategy = TARGETS[name]
    tried = 0

    @settings(
        max_examples=batch,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(strategy)
    def one(value: Any) -> None:
        nonlocal tried
        tried += 1
        check(value)

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        one()
    return tried


def main() -> None:
    parser = argparse.ArgumentParser(description="fuzz the companion's parsers")
    parser.add_argument("--seconds", type=float, default=600.0, help="in all, shared by targets")
    args = parser.parse_args()
    logging.getLogger("companion").setLevel(logging.ERROR)  # every rejection is a warning
    each = args.seconds / len(TARGETS)
    for name in TARGETS:
        began = time.monotonic()
        tried = fuzz(name, each)
        elapsed = time.monotonic() - began
        print(f"{name}: {tried} examples in {elapsed:.0f} s, 0 crashes", flush=True)


if __name__ == "__main__":
    main()
