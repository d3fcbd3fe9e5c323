"""A range sensor on the flight controller: what PX4 streams its companion on an onboard link.

``distance_sensor``: a rangefinder looking ahead, one ``DISTANCE_SENSOR`` per scan (a reading
of ``max_distance + 1`` when nothing is in range). ``obstacle_distance``: a proximity sensor
(a LightWare SF45 on the flight controller), one ``OBSTACLE_DISTANCE`` per scan: the scenario's
``rays`` traced round the vehicle, each 5 degree sector the nearest return in it, in
``MAV_FRAME_BODY_FRD``. Rays are traced on the true world (``World.ranges``: occluded, as a
real sensor is), with the ``[sensor]`` table's noise, dropout and seed. The payload is the
message's fields as MAVSDK's ``mavlink_direct`` hands them to the companion; the message itself
goes out on the stub's API link (``Autopilot.send_sensor``).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from companion.core.autopilot_sensors import ARRIVAL_NAME, SECTORS, UNKNOWN, key
from sim.scenario import SensorSpec
from sim.sensor import Emission, measured
from sim.world import World

MIN_DISTANCE_CM = 20
SECTOR_DEG = 360 // SECTORS


class AutopilotSensor:
    def __init__(self, world: World, spec: SensorSpec) -> None:
        assert spec.mavlink is not None
        self.world = world
        self.spec = spec
        self.rng = np.random.default_rng(spec.seed)
        self.max_cm = min(round(spec.range_m * 100), UNKNOWN - 2)
        rays = 1 if spec.mavlink == "distance_sensor" else spec.rays
        self.angles = 2 * math.pi * np.arange(rays) / rays
        """FRD angles from the vehicle's nose, clockwise, as NED's yaw turns."""

    def _ranges_cm(self, position: tuple[float, float], yaw: float, t: float) -> np.ndarray:
        """Each ray's reading [cm]: ``max_distance + 1`` where nothing answers."""
        ranges = self.world.ranges(position, yaw + self.angles, self.spec.range_m, t)
        read = measured(ranges, self.spec, self.rng)
        cm = np.clip(np.round(read * 100), MIN_DISTANCE_CM, self.max_cm)
        return np.where(np.isfinite(read), cm, self.max_cm + 1).astype(int)

    def emit(self, position: tuple[float, float], yaw: float, t: float, stamp: float) -> Emission:
        cm = self._ranges_cm(position, yaw, t)
        message: Any
        if self.spec.mavlink == "distance_sensor":
            message = mavlink.MAVLink_distance_sensor_message(
                round(t * 1e3), MIN_DISTANCE_CM, self.max_cm, int(cm[0]),
                mavlink.MAV_DISTANCE_SENSOR_LASER, 0, mavlink.MAV_SENSOR_ROTATION_NONE, 0,
            )  # fmt: skip
        else:
            sector = np.round(np.degrees(self.angles) / SECTOR_DEG).astype(int) % SECTORS
            nearest = np.full(SECTORS, self.max_cm + 1)
            np.minimum.at(nearest, sector, cm)
            message = mavlink.MAVLink_obstacle_distance_message(
                round(t * 1e6), mavlink.MAV_DISTANCE_SENSOR_LASER, [int(d) for d in nearest],
                SECTOR_DEG, MIN_DISTANCE_CM, self.max_cm, float(SECTOR_DEG), 0.0,
                mavlink.MAV_FRAME_BODY_FRD,
            )  # fmt: skip
        fields = {k: v for k, v in message.to_dict().items() if k != "mavpackettype"}
        payload = json.dumps(fields).encode()
        return Emission(ARRIVAL_NAME, key(message.get_type()), payload, message=message)
