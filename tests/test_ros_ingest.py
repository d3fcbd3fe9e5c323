"""ROS 2 messages into ingest: decoded, placed in local NED by REP-103 and the pose at the stamp,
and every kind of bad input rejected and counted while the flight goes on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.ingest import Ingest, Rejection
from companion.core.perception import Perception, Received
from companion.core.ros import DETECTIONS, LASER_SCAN, POINT_CLOUD, RosSection, typestore
from companion.core.tracker import Tracker
from companion.core.wire import ObstacleReport
from sim.ros_messages import attachment, laser_scan, point_cloud, rmw_zenoh_key

NOW = 1000.0
POSE = (10.0, 20.0, math.pi / 2)  # heading east
SCAN_KEY = rmw_zenoh_key("/scan", LASER_SCAN)

ROS = RosSection.model_validate(
    {
        "sensors": [
            {"name": "lidar", "topic": "/scan", "type": LASER_SCAN, "frame_id": "laser",
             "mount_m": [0.5, 0.0, 0.0]},
            {"name": "cloud", "topic": "/points", "type": POINT_CLOUD, "keys": "bridge",
             "frame_id": "lidar", "thin_m": 0.5},
            {"name": "boxes", "topic": "/detections", "type": DETECTIONS, "keys": "bridge",
             "frame_id": "camera"},
        ]
    }
)  # fmt: skip


def pose_at(stamp: float) -> tuple[float, float, float] | None:
    return POSE if NOW - 2.0 <= stamp <= NOW else None


def ingest() -> Ingest:
    return Ingest(pose_at=pose_at, ros=ROS)


def one_ray(r: float, n: int = 360) -> np.ndarray:
    ranges = np.full(n, np.inf)
    ranges[0] = r  # straight ahead of the sensor
    return ranges


def test_a_scan_on_rmw_zenohs_key_becomes_points_in_ned_by_mount_and_pose() -> None:
    verdict = ingest().accept(
        "lidar", laser_scan(one_ray(4.0), NOW - 0.05), NOW, SCAN_KEY, attachment(7, NOW)
    )
    assert isinstance(verdict, ObstacleReport)
    assert verdict.seq == 7  # the attachment's sequence number
    ((north, east),) = verdict.points_m
    assert (north, east) == pytest.approx((10.0, 24.5), abs=1e-3)  # 0.5 m mount + 4 m, east


def test_rays_without_a_return_are_dropped_and_counted_not_the_scan() -> None:
    ranges = one_ray(4.0)
    ranges[1:4] = np.nan  # REP-117: an invalid measurement
    ranges[4] = 0.01  # below range_min
    i = ingest()
    verdict = i.accept("lidar", laser_scan(ranges, NOW), NOW, SCAN_KEY, attachment(1, NOW))
    assert isinstance(verdict, ObstacleReport)
    assert len(verdict.points_m) == 1
    assert i.dropped_returns["lidar"] == 359  # NaN, too near, and +inf (no return)
    assert i.status(NOW)["sources"]["lidar"]["dropped_returns"] == 359


def test_a_cloud_keeps_the_band_around_the_vehicle_thinned_in_the_world_frame() -> None:
    wall = [(5.0, y, z) for y in np.arange(-1.0, 1.0, 0.05) for z in (-3.0, 0.0, 0.4, 2.5)]
    verdict = ingest().accept("cloud", point_cloud(np.array(wall), NOW, "map"), NOW, "points")
    assert isinstance(verdict, ObstacleReport)
    points = np.array(verdict.points_m)
    assert len(points) == 4  # z -3 and 2.5 out of the band; 0.5 m cells along 2 m
    assert np.allclose(points[:, 1], 5.0)  # ENU x (east) is our east; y is north
    assert points[:, 0].min() >= -1.0
    assert points[:, 0].max() < 1.0


def test_detections_are_objects_for_the_tracker() -> None:
    t = typestore().types
    box = t["vision_msgs/msg/BoundingBox3D"](
        center=t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=3.0, y=0.0, z=0.0),
            orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        size=t["geometry_msgs/msg/Vector3"](x=0.6, y=1.2, z=1.0),
    )
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=int(NOW), nanosec=0), frame_id="camera"
    )
    detection = t["vision_msgs/msg/Detection3D"](header=header, results=[], bbox=box, id="p1")
    array = t[DETECTIONS](header=header, detections=[detection])
    payload = bytes(typestore().serialize_cdr(array, DETECTIONS))
    perception = Perception(ingest(), Tracker())
    for k in range(3):
        perception.take([Received("boxes", payload, NOW + k * 0.1, "detections")], NOW + k * 0.1)
    (track,) = perception.tracker.estimates(NOW)
    assert track.position_m == pytest.approx((10.0, 23.0), abs=0.05)
    assert track.size_m == (1.2, 1.2)


def rejected(source: str, payload: bytes, key: str, extra: bytes | None = None) -> str:
    verdict = ingest().accept(source, payload, NOW, key, extra)
    assert isinstance(verdict, Rejection), verdict
    return verdict.reason


def test_truncated_cdr_is_rejected() -> None:
    assert rejected("lidar", laser_scan(one_ray(4.0), NOW)[:60], SCAN_KEY) == "cdr"


def test_a_wrong_type_hash_is_rejected() -> None:
    key = SCAN_KEY.rsplit("/", 1)[0] + "/RIHS01_" + "0" * 64
    assert rejected("lidar", laser_scan(one_ray(4.0), NOW), key) == "type_hash"


def test_another_type_on_the_topic_is_rejected() -> None:
    key = rmw_zenoh_key("/scan", POINT_CLOUD)
    assert rejected("lidar", point_cloud(np.zeros((1, 3)), NOW), key) == "wrong_type"


def test_a_huge_point_count_is_rejected_before_it_is_read() -> None:
    t = typestore().types
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=int(NOW), nanosec=0), frame_id="lidar"
    )
    field = t["sensor_msgs/msg/PointField"]
    fields = [field(name=c, offset=4 * i, datatype=7, count=1) for i, c in enumerate("xyz")]
    lying = t[POINT_CLOUD](
        header=header, height=2000, width=2000, fields=fields, is_bigendian=False,
        point_step=12, row_step=24000, data=np.zeros(12, dtype=np.uint8), is_dense=True,
    )  # fmt: skip
    payload = bytes(typestore().serialize_cdr(lying, POINT_CLOUD))
    assert rejected("cloud", payload, "points") == "too_many"


def test_a_stamp_outside_the_pose_history_is_rejected() -> None:
    assert rejected("lidar", laser_scan(one_ray(4.0), NOW - 5.0), SCAN_KEY) == "no_pose"


def test_an_unknown_frame_is_rejected() -> None:
    assert rejected("lidar", laser_scan(one_ray(4.0), NOW, "base_link"), SCAN_KEY) == (
        "unknown_frame"
    )


def test_a_json_report_on_a_ros_sensors_name_is_not_read_as_cdr() -> None:
    report = ObstacleReport(source="lidar", seq=0, stamp_s=NOW)
    assert isinstance(ingest().accept("lidar", report.to_json(), NOW), ObstacleReport)


def test_a_cloud_point_absurdly_far_from_its_sensor_refuses_the_cloud() -> None:
    far = np.array([[5.0, 0.0, 0.0], [1e6, 0.0, 0.0]])
    assert rejected("cloud", point_cloud(far, NOW), "points") == "implausible"
