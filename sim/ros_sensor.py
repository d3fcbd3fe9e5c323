"""The simulated sensor as a ROS 2 lidar: a LaserScan, or a PointCloud2 of the same returns,
ray-cast on the true world and put where a ROS 2 node puts it (rmw_zenoh's key with its
attachment, or the bridge's topic key).

Rays are traced on the world (``World.ranges``), so it sees what a lidar sees (unlike the JSON
sensor, it is occluded). Range noise and dropout (a NaN, REP-117) come from the scenario's
``[sensor]``, seeded. The sensor sits at the vehicle's centre, its x axis forward (FLU).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from companion.core.ros import LASER_SCAN, POINT_CLOUD, RosSensor
from sim.ros_messages import attachment, laser_scan, point_cloud, rmw_zenoh_key
from sim.scenario import SensorSpec
from sim.sensor import Emission, measured
from sim.world import World

FRAME = "laser"
CLOUD_LAYERS_M = (-0.2, 0.0, 0.2)
"""Heights of the cloud's rings (a multi-beam lidar) around the sensor's plane."""


def ros_topic(vehicle: str, kind: str) -> str:
    return f"/{vehicle}/{'scan' if kind == 'laser_scan' else 'points'}"


def companion_sensor(spec: SensorSpec, vehicle: str) -> RosSensor:
    """What the companion's ``[ros] sensors`` says for this simulated lidar."""
    assert spec.ros is not None
    return RosSensor(
        name="sim-lidar",
        topic=ros_topic(vehicle, spec.ros),
        type=LASER_SCAN if spec.ros == "laser_scan" else POINT_CLOUD,
        keys=spec.ros_keys,
        frame_id=FRAME,
    )


class RosLidar:
    def __init__(self, world: World, spec: SensorSpec, vehicle: str) -> None:
        assert spec.ros is not None
        self.world = world
        self.spec = spec
        self.sensor = companion_sensor(spec, vehicle)
        self.rng = np.random.default_rng(spec.seed)
        self.seq = 0
        self.angles = 2 * math.pi * np.arange(spec.rays) / spec.rays

    def cast(self, position: tuple[float, float], yaw: float, t: float) -> npt.NDArray[np.float64]:
        """The range of each ray (inf: no return), FLU angles from the sensor's x axis."""
        ranges = self.world.ranges(position, yaw - self.angles, self.spec.range_m, t)  # FLU: left
        return measured(ranges, self.spec, self.rng)

    def emit(self, position: tuple[float, float], yaw: float, t: float, stamp: float) -> Emission:
        ranges = self.cast(position, yaw, t)
        if self.spec.ros == "laser_scan":
            payload = laser_scan(ranges, stamp, FRAME)
        else:
            hit = np.isfinite(ranges)
            r, a = ranges[hit], self.angles[hit]
            ring = np.column_stack((r * np.cos(a), r * np.sin(a)))
            xyz = np.vstack(
                [np.column_stack((ring, np.full(len(ring), z))) for z in CLOUD_LAYERS_M]
            )
            payload = point_cloud(xyz, stamp, FRAME)
        sensor = self.sensor
        if sensor.keys == "rmw_zenoh":
            key, extra = rmw_zenoh_key(sensor.topic, sensor.type), attachment(self.seq, stamp)
        else:
            key, extra = sensor.topic.strip("/"), None
        self.seq += 1
        return Emission(sensor.name, key, payload, extra, ros=True)
