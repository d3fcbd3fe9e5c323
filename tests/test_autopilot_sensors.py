"""The flight controller's range sensors into ingest: DISTANCE_SENSOR and OBSTACLE_DISTANCE as
MAVSDK's ``mavlink_direct`` hands them over, placed by the pose, and every bad message
rejected and counted."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest

from companion.core.autopilot_sensors import ARRIVAL_NAME, UNKNOWN, key
from companion.core.ingest import Ingest, Rejection
from companion.core.section import validate
from companion.core.wire import ObstacleReport
from companion.errors import ConfigError
from companion.shell.config import CompanionConfig

pytestmark = pytest.mark.own_clock

NOW = 500.0
POSE = (10.0, 20.0, math.pi / 2)  # heading east


def ingest() -> Ingest:
    return Ingest(pose_at=lambda t: POSE)


def ranger(cm: int, **fields: Any) -> bytes:
    """A DISTANCE_SENSOR as MAVSDK gives it (with its message_id and message_name)."""
    body = {"message_id": 132, "message_name": "DISTANCE_SENSOR", "time_boot_ms": 1,
            "min_distance": 20, "max_distance": 1200, "current_distance": cm, "type": 0,
            "id": 0, "orientation": 0, "covariance": 0, "horizontal_fov": 0.0,
            "vertical_fov": 0.0, "quaternion": [0.0] * 4, "signal_quality": 0} | fields  # fmt: skip
    return json.dumps(body).encode()


def sectors(cm: dict[int, int], **fields: Any) -> bytes:
    distances = [UNKNOWN] * 72
    for i, d in cm.items():
        distances[i] = d
    body = {"message_id": 330, "message_name": "OBSTACLE_DISTANCE", "time_usec": 1,
            "sensor_type": 0, "distances": distances, "increment": 5, "min_distance": 20,
            "max_distance": 1000, "increment_f": 0.0, "angle_offset": 0.0,
            "frame": 12} | fields  # fmt: skip
    return json.dumps(body).encode()


def accept(payload: bytes, message: str, into: Ingest | None = None) -> Any:
    return (into or ingest()).accept(ARRIVAL_NAME, payload, NOW, key(message))


def test_a_rangefinder_reading_is_a_point_ahead_placed_by_the_pose() -> None:
    verdict = accept(ranger(345), "DISTANCE_SENSOR")
    assert isinstance(verdict, ObstacleReport)
    assert verdict.source == "autopilot.rangefinder0"
    ((north, east),) = verdict.points_m
    assert (north, east) == pytest.approx((10.0, 23.45))  # 3.45 m ahead, the nose east


def test_a_rangefinder_turned_right_sees_to_the_right() -> None:
    verdict = accept(ranger(200, orientation=2, id=3), "DISTANCE_SENSOR")  # YAW_90
    assert isinstance(verdict, ObstacleReport)
    assert verdict.source == "autopilot.rangefinder3"
    assert verdict.points_m[0] == pytest.approx((8.0, 20.0))  # right of east is south


@pytest.mark.parametrize("fields", [{"current_distance": 1201}, {"current_distance": 10},
                                    {"signal_quality": 1}])  # fmt: skip
def test_a_reading_outside_its_limits_or_invalid_is_no_return_counted(fields: Any) -> None:
    into = ingest()
    verdict = accept(ranger(345, **fields), "DISTANCE_SENSOR", into)
    assert isinstance(verdict, ObstacleReport)
    assert verdict.points_m == ()
    assert into.status(NOW)["sources"]["autopilot.rangefinder0"]["dropped_returns"] == 1


def test_a_rangefinder_looking_down_is_ignored_not_rejected() -> None:
    into = ingest()
    assert accept(ranger(300, orientation=25), "DISTANCE_SENSOR", into) is None  # PITCH_270
    assert into.status(NOW)["rejected"] == {}
    assert into.status(NOW)["sources"] == {}


def test_body_sectors_are_points_round_the_vehicle() -> None:
    into = ingest()
    verdict = accept(sectors({0: 250, 18: 100, 40: 1001}), "OBSTACLE_DISTANCE", into)
    assert isinstance(verdict, ObstacleReport)
    assert verdict.source == "autopilot.obstacle_distance"
    ahead, right = sorted(verdict.points_m, key=lambda p: -p[1])
    assert ahead == pytest.approx((10.0, 22.5))  # sector 0: the nose, east
    assert right == pytest.approx((9.0, 20.0))  # sector 18, 90 degrees right: south
    status = into.status(NOW)["sources"]["autopilot.obstacle_distance"]
    assert status["dropped_returns"] == 1  # max_distance + 1: nothing there


def test_north_aligned_sectors_ignore_the_heading() -> None:
    for frame in (0, 1):  # MAV_FRAME_GLOBAL, MAV_FRAME_LOCAL_NED
        verdict = accept(sectors({0: 300}, frame=frame), "OBSTACLE_DISTANCE")
        assert isinstance(verdict, ObstacleReport)
        assert verdict.points_m[0] == pytest.approx((13.0, 20.0))  # north, whatever the nose


def test_increment_f_and_angle_offset_place_the_sectors() -> None:
    payload = sectors({1: 200}, increment=0, increment_f=10.0, angle_offset=-10.0)
    verdict = accept(payload, "OBSTACLE_DISTANCE")
    assert isinstance(verdict, ObstacleReport)
    assert verdict.points_m[0] == pytest.approx((10.0, 22.0))  # -10 + 1 x 10 = the nose


def test_each_message_gets_its_own_sequence_and_arrival_stamp() -> None:
    into = ingest()
    first, second = (accept(ranger(300), "DISTANCE_SENSOR", into) for _ in range(2))
    assert (first.seq, second.seq) == (1, 2)
    assert second.stamp_s == NOW


@pytest.mark.parametrize(
    ("payload", "message", "reason"),
    [
        (b'{"current_dist', "DISTANCE_SENSOR", "invalid_json"),
        (ranger(300, current_distance="300"), "DISTANCE_SENSOR", "schema"),
        (ranger(300, current_distance=70000), "DISTANCE_SENSOR", "schema"),
        (json.dumps({"min_distance": 1}).encode(), "DISTANCE_SENSOR", "schema"),
        (sectors({}, distances=[100] * 71), "OBSTACLE_DISTANCE", "schema"),
        (sectors({}, angle_offset=float("nan")), "OBSTACLE_DISTANCE", "schema"),
        (sectors({}, increment=0), "OBSTACLE_DISTANCE", "schema"),
        (sectors({0: 100}, frame=7), "OBSTACLE_DISTANCE", "unknown_frame"),
        (ranger(300), "HEARTBEAT", "schema"),
        (b" " * 300_000, "DISTANCE_SENSOR", "too_large"),
    ],
)
def test_a_bad_message_is_rejected_counted_and_the_next_accepted(
    payload: bytes, message: str, reason: str
) -> None:
    into = ingest()
    verdict = accept(payload, message, into)
    assert isinstance(verdict, Rejection), verdict
    assert verdict.reason == reason, verdict
    assert into.status(NOW)["rejected"] == {reason: 1}
    assert isinstance(accept(ranger(300), "DISTANCE_SENSOR", into), ObstacleReport)


def test_no_one_on_the_network_may_pose_as_the_flight_controller() -> None:
    report = ObstacleReport(source="autopilot.obstacle_distance", seq=0, stamp_s=NOW)
    verdict = ingest().accept("autopilot.obstacle_distance", report.to_json(), NOW)
    assert isinstance(verdict, Rejection)
    assert verdict.reason == "unknown_source"


def test_taking_obstacle_distance_while_sending_it_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="obstacle_distance_hz = 0"):
        validate(CompanionConfig, {"mavlink": {"sensors": ["OBSTACLE_DISTANCE"]}}, "test")
    data = {"mavlink": {"sensors": ["OBSTACLE_DISTANCE"], "obstacle_distance_hz": 0}}
    config = validate(CompanionConfig, data, "test")
    assert config.mavlink.sensors == ["OBSTACLE_DISTANCE"]
