"""ROS 2 messages as a ROS 2 node puts them on Zenoh: CDR from rosbags, rmw_zenoh's key and its
attachment. The simulator's sensor publishes with these when a scenario asks for ROS 2."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from companion.core.ros import LASER_SCAN, POINT_CLOUD, dds_type, type_hash, typestore


def _header(stamp_s: float, frame: str) -> Any:
    t = typestore().types
    sec = math.floor(stamp_s)
    return t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=int((stamp_s - sec) * 1e9)),
        frame_id=frame,
    )


def laser_scan(ranges: np.ndarray, stamp_s: float, frame: str = "laser") -> bytes:
    """A 360-degree scan whose first ray points along the sensor's x axis."""
    n = len(ranges)
    msg = typestore().types[LASER_SCAN](
        header=_header(stamp_s, frame),
        angle_min=0.0,
        angle_max=2 * math.pi * (n - 1) / n,
        angle_increment=2 * math.pi / n,
        time_increment=0.0,
        scan_time=0.1,
        range_min=0.1,
        range_max=30.0,
        ranges=np.asarray(ranges, dtype=np.float32),
        intensities=np.zeros(0, dtype=np.float32),
    )
    return bytes(typestore().serialize_cdr(msg, LASER_SCAN))


def point_cloud(xyz: np.ndarray, stamp_s: float, frame: str = "lidar") -> bytes:
    t = typestore().types
    field = t["sensor_msgs/msg/PointField"]
    points = np.asarray(xyz, dtype=np.float32)
    msg = t[POINT_CLOUD](
        header=_header(stamp_s, frame),
        height=1,
        width=len(points),
        fields=[field(name=c, offset=4 * i, datatype=7, count=1) for i, c in enumerate("xyz")],
        is_bigendian=False,
        point_step=12,
        row_step=12 * len(points),
        data=np.frombuffer(points.tobytes(), dtype=np.uint8),
        is_dense=True,
    )
    return bytes(typestore().serialize_cdr(msg, POINT_CLOUD))


def rmw_zenoh_key(topic: str, ros_type: str, domain: int = 0) -> str:
    return f"{domain}/{topic.strip('/')}/{dds_type(ros_type)}/{type_hash(ros_type)}"


def attachment(seq: int, stamp_s: float) -> bytes:
    """rmw_zenoh's: sequence number, source timestamp [ns], a 16-byte gid (zenoh-ext, LE)."""
    return (
        seq.to_bytes(8, "little", signed=True)
        + int(stamp_s * 1e9).to_bytes(8, "little", signed=True)
        + bytes(range(16))
    )
