"""The simulated obstacle sensor: scans the true world and publishes reports over Zenoh.

Within range (and field of view, centred on the heading) it reports the discrete obstacles as
objects (centre, velocity for moving ones, footprint, covariance) and map walls as points on
their exposed faces (where a range sensor's returns lie),
each scan stamped and numbered. Noise, dropout, false alarms and latency come from the scenario's
``[sensor]`` table, all drawn from one seeded generator, so a scan sequence repeats exactly.
No occlusion: the sensor sees through obstacles (a simplification, conservative for planning).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt
from pydantic_core import to_json

from companion.core.wire import OBSTACLE_SCHEMA, ObstacleReport
from sim.scenario import SensorSpec
from sim.world import Cylinder, Polygon, Shape, World, moved

FALSE_ALARM_SIZE_M = 0.5
SOURCE = "sim-sensor"
"""The JSON sensor's source name (its key's last part)."""


class Detection(NamedTuple):
    """What a shape's detection takes from the shape alone, worked out once for every scan."""

    kind: Literal["box", "circle"]
    size: tuple[float, float]
    centre: tuple[float, float] | None
    """A polygon's reported centre (its bounds'); None: where the shape is at the scan."""
    velocity: tuple[float, float] | None
    """A mover's true velocity (reported with noise); None: a still shape."""


def detection(shape: Shape) -> Detection:
    """How ``shape`` is reported: a polygon as the box of its bounds, a cylinder as a circle."""
    if isinstance(shape, Polygon):
        (ln, le), (hn, he) = shape.bounds()
        return Detection("box", (hn - ln, he - le), ((ln + hn) / 2, (le + he) / 2), None)
    moving = shape.velocity != (0.0, 0.0)
    velocity = (float(shape.velocity[0]), float(shape.velocity[1])) if moving else None
    if isinstance(shape, Cylinder):
        diameter = float(2 * shape.radius)
        return Detection("circle", (diameter, diameter), None, velocity)
    return Detection("box", (float(shape.size[0]), float(shape.size[1])), None, velocity)


class Sensor:
    """One sensor's seeded state: ``scan`` is pure but for the generator and the counter."""

    def __init__(self, world: World, spec: SensorSpec, source: str = SOURCE) -> None:
        self.world = world
        self.spec = spec
        self.source = source
        self.rng = np.random.default_rng(spec.seed)
        self.seq = 0
        self.detections = [detection(s) for s in world.shapes]
        self.motions = [
            (s.center_at(0.0), (0.0, 0.0)) if isinstance(s, Polygon) else (s.center, s.velocity)
            for s in world.shapes
        ]
        """Each shape's centre and velocity, for :func:`moved` (as :meth:`Shape.center_at` moves
        it; a polygon does not move): the shapes' own methods, every scan, cost more."""
        variance = max(spec.noise_m, 1e-3) ** 2
        self.covariance = ((variance, 0.0), (0.0, variance))

    def _in_view(
        self, position: tuple[float, float], yaw: float, targets: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.bool_]:
        """Which of ``targets`` (n, 2) lie within the field of view, centred on ``yaw``."""
        if self.spec.fov_deg >= 360.0:
            return np.ones(len(targets), dtype=np.bool_)
        bearing = np.arctan2(targets[:, 1] - position[1], targets[:, 0] - position[0])
        off = np.remainder(bearing - yaw + math.pi, math.tau) - math.pi
        return np.asarray(np.abs(off) <= math.radians(self.spec.fov_deg) / 2)

    def _object(self, seen: Detection, centre: Sequence[float]) -> dict[str, Any]:
        """One detection of a shape whose centre is now ``centre`` [north, east]: that centre
        (a polygon's: its bounds') and a mover's velocity, with the noise; the fields of a
        :class:`DetectedObject` as its JSON has them (a still shape's velocity left out). In
        Python floats, the same numbers numpy's two-element arrays gave, drawn in the same
        order: the arrays cost more than the arithmetic."""
        sigma, velocity = self.spec.noise_m, seen.velocity
        if velocity is not None:
            dn, de = self.rng.normal(0, sigma, 2).tolist()
            velocity = (velocity[0] + dn, velocity[1] + de)
        north, east = seen.centre or centre
        dn, de = self.rng.normal(0.0, sigma, 2).tolist()
        found: dict[str, Any] = {
            "position_m": (north + dn, east + de),
            "size_m": seen.size,
            "shape": seen.kind,
        }
        if velocity is not None:
            found["velocity_mps"] = velocity
        found["covariance_m2"] = self.covariance
        return found

    def scan(
        self, position: tuple[float, float], yaw: float, t: float, stamp: float
    ) -> ObstacleReport:
        """What the sensor reports from ``position`` at world time ``t``, stamped ``stamp``."""
        return ObstacleReport.model_validate(self.fields(position, yaw, t, stamp))

    def payload(self, position: tuple[float, float], yaw: float, t: float, stamp: float) -> bytes:
        """:meth:`scan`'s JSON, written from its fields: the bytes ``scan(...).to_json()`` gives
        (a test), without building the report the companion builds again from them (its
        validation and its serialisation were 70 us of a scan's 170)."""
        return to_json(self.fields(position, yaw, t, stamp))

    def fields(
        self, position: tuple[float, float], yaw: float, t: float, stamp: float
    ) -> dict[str, Any]:
        """The next scan's report as its JSON has it (``ObstacleReport.to_json``: aliases, the
        fields in order, none null)."""
        spec, rng = self.spec, self.rng
        objects: list[dict[str, Any]] = []
        distances = self.world.shape_distances(position, t).tolist() if self.world.shapes else []
        near = [i for i, d in enumerate(distances) if d <= spec.range_m]
        if near:  # a map's scan has none: numpy's calls on nothing were 10 us of it
            centres = [moved(*self.motions[i], t) for i in near]
            seen = self._in_view(position, yaw, np.array(centres, dtype=np.float64))
            for i, centre, visible in zip(near, centres, seen, strict=True):
                if not visible or rng.random() < spec.dropout:
                    continue
                objects.append(self._object(self.detections[i], centre))
        for _ in range(rng.poisson(spec.false_alarm_rate)):
            r, bearing = (
                spec.range_m * math.sqrt(rng.random()),
                yaw + rng.uniform(-math.pi, math.pi),
            )
            objects.append(
                {
                    "position_m": (
                        position[0] + r * math.cos(bearing),
                        position[1] + r * math.sin(bearing),
                    ),
                    "size_m": (FALSE_ALARM_SIZE_M, FALSE_ALARM_SIZE_M),
                    "shape": "circle",
                }
            )
        points: list[list[float]] = []  # pairs as lists: JSON has no tuples (20 us a map's scan)
        if self.world.cells is not None and spec.max_points > 0:
            kept = self.world.cells.surface_points_within(position, spec.range_m)
            if spec.fov_deg < 360.0:  # the masks' copies of a thousand returns cost 10-20 us
                kept = kept[self._in_view(position, yaw, kept)]
            returned = rng.random(len(kept)) >= spec.dropout  # drawn with no dropout too: the
            if spec.dropout > 0:  # scans' stream is the same whatever the spec's dropout
                kept = kept[returned]
            if len(kept) > spec.max_points:
                kept = kept[np.sort(rng.choice(len(kept), spec.max_points, replace=False))]
            noisy = kept + rng.normal(0.0, spec.noise_m, kept.shape)
            points = noisy.tolist()
        self.seq += 1
        return {
            "schema": OBSTACLE_SCHEMA,
            "source": self.source,
            "seq": self.seq - 1,
            "stamp_s": float(stamp),
            "frame": "local_ned",
            "objects": objects,
            "points_m": points,
        }


def measured(
    ranges: npt.NDArray[np.float64], spec: SensorSpec, rng: np.random.Generator
) -> npt.NDArray[np.float64]:
    """True ranges as a range sensor reads them: each return with the spec's noise, a dropout
    NaN (REP-117's no reading), no return (inf) kept as it is."""
    noisy = ranges + rng.normal(0.0, spec.noise_m, len(ranges))
    noisy[rng.random(len(ranges)) < spec.dropout] = np.nan
    return np.where(np.isfinite(ranges), noisy, ranges)


@dataclass(frozen=True)
class Emission:
    """One scan as it goes out: the source, its key, its bytes, an attachment; ``ros`` when it
    is a ROS 2 message (the companion judges it with its key and attachment)."""

    source: str
    key: str
    payload: bytes
    attachment: bytes | None = None
    ros: bool = False
    message: Any = None
    """A MAVLink message the autopilot sends its companion (the payload is its fields as
    MAVSDK gives them): a sensor on the flight controller."""

    @property
    def keyed(self) -> bool:
        """Whether the companion judges it by its key (a ROS 2 message, an autopilot's)."""
        return self.ros or self.message is not None


Emit = Callable[[tuple[float, float], float, float, float], Emission]
"""``emit(position, yaw, t, stamp)``: one scan from ``position`` at world time ``t``."""


def emitter(world: World, spec: SensorSpec, vehicle: str, key: str) -> Emit:
    """The scenario's sensor: JSON reports on ``key``, a ROS 2 lidar (``spec.ros``), or the
    flight controller's (``spec.mavlink``)."""
    if spec.mavlink is not None:
        from sim.autopilot_sensor import AutopilotSensor

        return AutopilotSensor(world, spec).emit
    if spec.ros is not None:
        from sim.ros_sensor import RosLidar  # rosbags loads only for a ROS scenario

        return RosLidar(world, spec, vehicle).emit
    sensor = Sensor(world, spec)

    def emit(position: tuple[float, float], yaw: float, t: float, stamp: float) -> Emission:
        return Emission(sensor.source, key, sensor.payload(position, yaw, t, stamp))

    return emit


Pose = Callable[[], tuple[tuple[float, float], float]]
"""Returns the vehicle's ``([north, east], yaw)`` now."""


async def publish(
    emit: Emit,
    spec: SensorSpec,
    put: Callable[[Emission], None],
    pose: Pose,
    world_time: Callable[[], float],
    stamp: Callable[[], float],
) -> None:
    """Scan at the sensor's rate and hand each scan to ``put`` after the configured latency."""
    loop = asyncio.get_running_loop()
    period = 1.0 / spec.rate_hz
    next_scan = loop.time()
    while True:
        position, yaw = pose()
        loop.call_later(spec.latency_s, put, emit(position, yaw, world_time(), stamp()))
        next_scan += period
        await asyncio.sleep(max(0.0, next_scan - loop.time()))
