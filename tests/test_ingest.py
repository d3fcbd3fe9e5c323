"""Ingest's judgement of single payloads, source health, and the body-to-local conversion."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic_core import from_json

from companion.core.ingest import Ingest, Rejection, parsed, to_local
from companion.core.section import validate
from companion.core.wire import DetectedObject, ObstacleReport
from companion.errors import ConfigError
from companion.shell.zenoh_session import ZenohConfig

pytestmark = pytest.mark.own_clock


NOW = 1_000.0


def payload(seq: int = 0, **fields: object) -> bytes:
    base = ObstacleReport(
        source="s",
        seq=seq,
        stamp_s=NOW,
        objects=(DetectedObject(position_m=(1.0, 2.0), size_m=(1.0, 1.0)),),
    )
    return json.dumps(json.loads(base.to_json()) | fields).encode()


def test_a_good_report_is_accepted_and_its_source_is_known() -> None:
    ingest = Ingest()
    report = ingest.accept("s", payload(), NOW)
    assert isinstance(report, ObstacleReport)
    assert ingest.sources["s"].received == 1


def test_sequence_gaps_measure_loss() -> None:
    ingest = Ingest()
    for seq in (0, 1, 4, 5, 9):
        ingest.accept("s", payload(seq), NOW)
    health = ingest.sources["s"]
    assert (health.received, health.lost) == (5, 5)
    assert health.loss_rate == 0.5
    assert health.age(NOW + 2.0) == 2.0


def test_a_dropped_source_starts_afresh() -> None:
    ingest = Ingest()
    ingest.accept("s", payload(7), NOW)
    ingest.drop_source("s")
    assert isinstance(ingest.accept("s", payload(0), NOW), ObstacleReport)


def test_body_frame_needs_a_pose_and_is_turned_into_the_local_frame() -> None:
    body = payload(frame="body")
    assert Ingest().accept("s", body, NOW) == Rejection(
        "no_pose", "s", "no vehicle pose at the report's stamp"
    )
    ingest = Ingest(pose_at=lambda t: (10.0, 20.0, math.pi / 2))  # facing east
    report = ingest.accept("s", body, NOW)
    assert isinstance(report, ObstacleReport)
    assert report.frame == "local_ned"
    # 1 m forward (east), 2 m right (south) of (10, 20):
    assert report.objects[0].position_m == pytest.approx((8.0, 21.0))


@given(st.floats(-math.pi, math.pi), st.floats(0.1, 5.0), st.floats(0.1, 5.0))
def test_turning_keeps_covariance_symmetric_and_its_trace(yaw: float, a: float, d: float) -> None:
    obj = DetectedObject(
        position_m=(1.0, 0.0),
        size_m=(2.0, 1.0),
        covariance_m2=((a, 0.3 * min(a, d)), (0.3 * min(a, d), d)),
    )
    report = ObstacleReport(source="s", seq=0, stamp_s=0.0, frame="body", objects=(obj,))
    (turned,) = to_local(report, (0.0, 0.0, yaw)).objects
    (p, q), (r, s) = turned.covariance_m2  # type: ignore[misc]
    assert q == pytest.approx(r)
    assert p + s == pytest.approx(a + d)
    assert turned.size_m[0] * turned.size_m[1] >= 2.0 - 1e-9  # the local box holds the turned one


def test_rejections_are_logged_at_most_once_per_interval(caplog: pytest.LogCaptureFixture) -> None:
    ingest = Ingest()
    with caplog.at_level("WARNING"):
        for i in range(5):
            ingest.accept("s", b"junk", NOW + i)
    assert ingest.rejected[("invalid_json", "*")] == 5  # not a live source: counted under *
    assert len(caplog.records) == 1
    assert "invalid_json" in caplog.records[0].getMessage()


def test_zenoh_config_carries_tls_and_user_password(tmp_path: Path) -> None:
    for name in ("ca.pem", "me.pem", "me.key"):
        (tmp_path / name).write_text("x")
    (tmp_path / "password").write_text("s3cret\n")
    config = ZenohConfig(
        mode="client",
        connect=["tls/127.0.0.1:7448"],
        tls_root_ca=tmp_path / "ca.pem",
        tls_certificate=tmp_path / "me.pem",
        tls_private_key=tmp_path / "me.key",
        user="drone",
        password_file=tmp_path / "password",
    )
    document = json.loads(config.json5())
    assert document["transport"]["link"]["tls"]["enable_mtls"] is True
    assert document["transport"]["auth"]["usrpwd"] == {"user": "drone", "password": "s3cret"}
    assert document["scouting"]["multicast"]["enabled"] is False
    assert "listen" not in document  # a client listens on nothing


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"connect": ["127.0.0.1:7447"]}, "not a Zenoh endpoint"),
        ({"tls_certificate": "/etc/hostname"}, "go together"),
        ({"tls_root_ca": "/nowhere/ca.pem"}, "does not exist"),
    ],
    ids=["endpoint", "half-mtls", "missing-file"],
)
def test_bad_zenoh_config_is_refused(fields: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        validate(ZenohConfig, fields, "test.toml")


def _same(a: object, b: object) -> bool:
    """Equal values of equal types, floats with the sign of zero (no NaN: it is refused)."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    return type(a) is type(b) and a == b


REPORT = ObstacleReport(
    source="lidar",
    seq=3,
    stamp_s=12.345,
    objects=(DetectedObject(position_m=(1.5, -2.25), size_m=(1.0, 1.0), sensor_id="t\u00e9"),),
    points_m=((0.1, 0.2),),
).to_json()


@given(
    st.one_of(
        st.binary(max_size=64),
        st.floats().map(lambda x: json.dumps({"a": x}).encode()),
        st.tuples(
            st.integers(0, len(REPORT)), st.integers(0, 3), st.binary(min_size=0, max_size=3)
        ).map(lambda c: REPORT[: c[0]] + c[2] + REPORT[c[0] + c[1] :]),
    )
)
def test_the_fast_json_reader_reads_what_pythons_reads_as_the_same_value(payload: bytes) -> None:
    """``ingest.parsed`` takes pydantic's reader where it reads: never a value, or a verdict,
    that Python's reader (the reference, which names NaN) would not give."""
    try:
        fast = from_json(payload, allow_inf_nan=False)
    except ValueError:
        return
    assert _same(json.loads(payload), fast)
    assert _same(parsed(payload), fast)
