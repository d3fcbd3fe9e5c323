"""ROS 2 sensor messages as obstacle reports, without a ROS install (docs/ros2.md).

CDR is decoded by ``rosbags``' typestore (it ships the ROS 2 message definitions and computes
their RIHS01 type hashes, so the keys rmw_zenoh uses are built, not copied); ``vision_msgs``,
not in it, is registered from its definitions here. Frames follow REP-103: a sensor frame is
FLU (x forward, y left, z up), mounted on the body by ``[ros.sensors] mount``; the world frame
(``world_frame``, ``map``) is ENU aligned with the autopilot's local origin. Everything comes out
in our local NED, placed by the vehicle's pose at the message's stamp.

- ``sensor_msgs/msg/LaserScan``: each valid range (finite, within ``range_min..range_max``,
  REP-117: NaN and infinity are no return, dropped and counted) is a surface point.
- ``sensor_msgs/msg/PointCloud2``: ``x, y, z`` float32 or float64 fields; points within
  ``min_height_m..max_height_m`` of the body are kept, thinned to one per ``thin_m`` cell.
- ``vision_msgs/msg/Detection3DArray``: each box is an object for the tracker (a circle as wide
  as the box's larger side: the box's turn is not kept).
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from pydantic import Field, field_validator

from companion.core.section import Section
from companion.core.wire import DetectedObject, ObstacleReport

LASER_SCAN = "sensor_msgs/msg/LaserScan"
POINT_CLOUD = "sensor_msgs/msg/PointCloud2"
DETECTIONS = "vision_msgs/msg/Detection3DArray"
RosType = Literal[
    "sensor_msgs/msg/LaserScan", "sensor_msgs/msg/PointCloud2", "vision_msgs/msg/Detection3DArray"
]

VISION_MSGS = {  # vision_msgs 4 (ROS 2 Humble and later), the fields we read and their parents
    "vision_msgs/msg/ObjectHypothesis": "string class_id\nfloat64 score\n",
    "vision_msgs/msg/ObjectHypothesisWithPose": (
        "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n"
    ),
    "vision_msgs/msg/BoundingBox3D": "geometry_msgs/Pose center\ngeometry_msgs/Vector3 size\n",
    "vision_msgs/msg/Detection3D": (
        "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n"
        "vision_msgs/BoundingBox3D bbox\nstring id\n"
    ),
    "vision_msgs/msg/Detection3DArray": (
        "std_msgs/Header header\nvision_msgs/Detection3D[] detections\n"
    ),
}

MAX_SENSOR_RANGE_M = 10_000.0
"""A cloud point farther from its sensor is garbage, and its cloud is refused."""
MAX_CLOUD_POINTS = 1_000_000
"""A cloud with more points is refused before it is read (a 64-beam lidar sends ~130 000)."""


@functools.cache
def typestore() -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    for name, text in VISION_MSGS.items():
        store.register(get_types_from_msg(text, name))
    return store


def dds_type(ros_type: str) -> str:
    """A type as DDS and rmw_zenoh name it: ``sensor_msgs::msg::dds_::LaserScan_``."""
    package, kind, name = ros_type.split("/")
    return f"{package}::{kind}::dds_::{name}_"


@functools.cache
def type_hash(ros_type: str) -> str:
    """The RIHS01 hash rmw_zenoh puts in its keys (REP-2011)."""
    return str(typestore().hash_rihs01(ros_type))


class RosSensor(Section):
    """One ROS 2 sensor topic the companion takes obstacles from."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]{1,64}$", description="its source name")
    topic: str = Field(pattern=r"^/?[A-Za-z0-9_/~]{1,200}$", description="e.g. /scan")
    type: RosType = Field(description="the message type")
    keys: Literal["rmw_zenoh", "bridge"] = Field(
        "rmw_zenoh",
        description="rmw_zenoh: <domain>/<topic>/<type>/<hash>; bridge: <topic> (ros2dds)",
    )
    frame_id: str = Field(description="the frame its header names (its own mounting below)")
    mount_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="the sensor's origin on the body, FLU [m]"
    )
    mount_yaw_deg: float = Field(
        0.0, ge=-180, le=180, description="its x axis from the body's forward, anticlockwise [deg]"
    )
    min_height_m: float = Field(-1.0, description="cloud points lower than this on the body go [m]")
    max_height_m: float = Field(1.0, description="and higher than this [m]")
    thin_m: float = Field(0.25, gt=0, description="one cloud point kept per cell this wide [m]")


class RosSection(Section):
    """ROS 2 sensors over Zenoh: rmw_zenoh's keys or zenoh-bridge-ros2dds's (docs/ros2.md)."""

    domain_id: int = Field(0, ge=0, le=232, description="ROS_DOMAIN_ID, in rmw_zenoh's keys")
    world_frame: str = Field("map", description="the ENU frame aligned with the local origin")
    sensors: list[RosSensor] = Field(default_factory=list, description="the topics to take")

    @field_validator("sensors")
    @classmethod
    def _names_unique(cls, sensors: list[RosSensor]) -> list[RosSensor]:
        names = [s.name for s in sensors]
        if len(set(names)) != len(names):
            raise ValueError(f"sensor names must differ: {names}")
        return sensors

    def key(self, sensor: RosSensor) -> str:
        """The key expression to subscribe: any type and hash on rmw_zenoh's, so that a
        mismatch is refused and counted rather than unheard."""
        topic = sensor.topic.strip("/")
        return f"{self.domain_id}/{topic}/*/*" if sensor.keys == "rmw_zenoh" else topic


@dataclass(frozen=True)
class Refused:
    reason: str
    detail: str


Pose = tuple[float, float, float]


def sequence_number(attachment: bytes | None) -> int | None:
    """rmw_zenoh's attachment: sequence number (int64), source timestamp (int64), the
    publisher's 16-byte gid, serialized by zenoh-ext (little-endian). None if absent or short."""
    if attachment is None or len(attachment) < 16:
        return None
    return int.from_bytes(attachment[:8], "little", signed=True)


def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + float(header.stamp.nanosec) * 1e-9


def _place(
    forward_left: npt.NDArray[np.float64], sensor: RosSensor, pose: Pose
) -> npt.NDArray[np.float64]:
    """Sensor-frame FLU ``[x, y]`` points in local NED ``[north, east]``."""
    a = math.radians(sensor.mount_yaw_deg)
    x = sensor.mount_m[0] + forward_left[:, 0] * math.cos(a) - forward_left[:, 1] * math.sin(a)
    y = sensor.mount_m[1] + forward_left[:, 0] * math.sin(a) + forward_left[:, 1] * math.cos(a)
    north, east, yaw = pose
    right = -y  # FLU's left is our body's minus right
    return np.column_stack(
        (
            north + x * math.cos(yaw) - right * math.sin(yaw),
            east + x * math.sin(yaw) + right * math.cos(yaw),
        )
    )


def _cloud_xyz(msg: Any) -> npt.NDArray[np.float64] | Refused:
    fields = {f.name: f for f in msg.fields}
    if not {"x", "y", "z"} <= set(fields):
        return Refused("schema", "a PointCloud2 without x, y, z fields")
    kinds = {7: "f4", 8: "f8"}  # PointField FLOAT32, FLOAT64
    if any(fields[c].datatype not in kinds for c in "xyz"):
        return Refused("schema", "x, y, z must be FLOAT32 or FLOAT64")
    n = int(msg.width) * int(msg.height)
    step = int(msg.point_step)
    data = np.asarray(msg.data, dtype=np.uint8)
    end = max(fields[c].offset + (4 if fields[c].datatype == 7 else 8) for c in "xyz")
    if step < end or len(data) < n * step or int(msg.row_step) * int(msg.height) > len(data):
        return Refused("schema", f"{n} points of {step} bytes do not fit {len(data)} bytes")
    order = ">" if msg.is_bigendian else "<"
    dtype = np.dtype(
        {
            "names": ["x", "y", "z"],
            "formats": [order + kinds[fields[c].datatype] for c in "xyz"],
            "offsets": [fields[c].offset for c in "xyz"],
            "itemsize": step,
        }
    )
    rows = data[: n * step].view(dtype) if msg.height == 1 else _rows(msg, data, dtype)
    return np.column_stack((rows["x"], rows["y"], rows["z"])).astype(np.float64)


def _rows(msg: Any, data: npt.NDArray[np.uint8], dtype: np.dtype[Any]) -> Any:
    width, step, row = int(msg.width), int(msg.point_step), int(msg.row_step)
    return np.concatenate(
        [data[r * row : r * row + width * step].view(dtype) for r in range(int(msg.height))]
    )


def _thin(points: npt.NDArray[np.float64], cell: float) -> npt.NDArray[np.float64]:
    """One point per ``cell``-wide square (the first of each), in a stable order."""
    if len(points) == 0:
        return points
    cells = np.floor(points / cell).astype(np.int64)
    cells -= cells.min(axis=0)
    flat = cells[:, 0] * (int(cells[:, 1].max()) + 1) + cells[:, 1]  # one integer per cell
    _, first = np.unique(flat, return_index=True)
    kept: npt.NDArray[np.float64] = points[np.sort(first)]
    return kept


@dataclass(frozen=True)
class Decoded:
    """A ROS message made into a report, and the returns dropped on the way (REP-117's NaN and
    infinity, ranges outside the scan's limits)."""

    report: ObstacleReport
    dropped_returns: int


def decode(
    section: RosSection,
    sensor: RosSensor,
    key: str,
    payload: bytes,
    seq: int,
    pose_at: Any,
    max_points: int,
) -> Decoded | Refused:
    """One message on ``key`` from ``sensor``, as a local-frame report numbered ``seq``."""
    if sensor.keys == "rmw_zenoh":
        parts = key.rsplit("/", 2)
        if len(parts) != 3 or parts[1] != dds_type(sensor.type):
            return Refused(
                "wrong_type", f"{parts[1] if len(parts) == 3 else key} is not {sensor.type}"
            )
        if parts[2] != type_hash(sensor.type):
            return Refused("type_hash", f"{parts[2][:20]}... is not {sensor.type}'s RIHS01 hash")
    try:
        msg = typestore().deserialize_cdr(payload, sensor.type)
    except Exception as exc:  # rosbags raises SerdeError, struct.error, IndexError...
        return Refused("cdr", f"not a {sensor.type} in CDR: {str(exc)[:100]}")
    stamp = _stamp(msg.header)
    frame = msg.header.frame_id
    if frame not in (sensor.frame_id, section.world_frame):
        return Refused(
            "unknown_frame",
            f"frame {frame!r}: expected {sensor.frame_id!r} or {section.world_frame!r}",
        )
    in_world = frame == section.world_frame
    pose = None if in_world else pose_at(stamp)
    if not in_world and pose is None:
        return Refused("no_pose", f"no vehicle pose at stamp {stamp:.3f}")
    dropped = 0
    points = np.zeros((0, 2))
    objects: list[DetectedObject] = []
    if sensor.type == LASER_SCAN:
        ranges = np.asarray(msg.ranges, dtype=np.float64)
        if len(ranges) > MAX_CLOUD_POINTS:
            return Refused("too_many", f"{len(ranges)} ranges")
        angles = msg.angle_min + msg.angle_increment * np.arange(len(ranges))
        valid = np.isfinite(ranges) & (ranges >= msg.range_min) & (ranges <= msg.range_max)
        if not (math.isfinite(msg.angle_min) and math.isfinite(msg.angle_increment)):
            return Refused("not_finite", "angle_min or angle_increment is not finite")
        dropped = int(len(ranges) - valid.sum())
        r, a = ranges[valid], angles[valid]
        flu = np.column_stack((r * np.cos(a), r * np.sin(a)))
        points = _world_or_placed(flu, sensor, pose, in_world)
    elif sensor.type == POINT_CLOUD:
        if int(msg.width) * int(msg.height) > MAX_CLOUD_POINTS:
            return Refused(
                "too_many", f"{int(msg.width) * int(msg.height)} points > {MAX_CLOUD_POINTS}"
            )
        xyz = _cloud_xyz(msg)
        if isinstance(xyz, Refused):
            return xyz
        finite = np.isfinite(xyz).all(axis=1)
        dropped = int(len(xyz) - finite.sum())
        xyz = xyz[finite]
        if len(xyz) and np.abs(xyz).max() > MAX_SENSOR_RANGE_M:
            return Refused("implausible", f"a point beyond {MAX_SENSOR_RANGE_M:g} m of the sensor")
        height = xyz[:, 2] + (0.0 if in_world else sensor.mount_m[2])
        band = xyz[(height >= sensor.min_height_m) & (height <= sensor.max_height_m)]
        points = _thin(_world_or_placed(band[:, :2], sensor, pose, in_world), sensor.thin_m)
    else:
        for d in msg.detections:
            c, size = d.bbox.center.position, d.bbox.size
            values = (c.x, c.y, size.x, size.y)
            if not all(math.isfinite(v) for v in values) or min(size.x, size.y) < 0:
                return Refused("not_finite", "a detection's box is not finite and positive")
            ((n, e),) = _world_or_placed(np.array([[c.x, c.y]]), sensor, pose, in_world)
            width = max(size.x, size.y)
            objects.append(
                DetectedObject.model_construct(
                    position_m=(float(n), float(e)),
                    size_m=(width, width),
                    shape="circle",
                    velocity_mps=None,
                    covariance_m2=None,
                    sensor_id=d.id[:64] or None,
                )
            )
    if len(points) > max_points:  # the nearest first: they matter most
        here = np.array(pose[:2]) if pose is not None else points.mean(axis=0)
        points = points[np.argsort(np.hypot(*(points - here).T))[:max_points]]
    report = ObstacleReport.model_construct(
        schema_name="companion.obstacles/1",
        source=sensor.name,
        seq=seq,
        stamp_s=stamp,
        frame="local_ned",
        objects=tuple(objects),
        points_m=tuple(map(tuple, np.round(points, 3).tolist())),
    )
    return Decoded(report, dropped)


def _world_or_placed(
    xy: npt.NDArray[np.float64], sensor: RosSensor, pose: Pose | None, in_world: bool
) -> npt.NDArray[np.float64]:
    """FLU sensor points placed by the pose, or ENU world points as NED (north = y)."""
    if in_world or pose is None:
        return np.column_stack((xy[:, 1], xy[:, 0])) if len(xy) else np.zeros((0, 2))
    return _place(xy, sensor, pose)


SOURCE_NAME = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")
