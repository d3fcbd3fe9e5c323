"""Scenario files: a TOML world a user can write by hand, checked before anything flies.

Unknown keys, missing required keys and impossible values (a negative radius, a start inside an
obstacle, a missing map file) are refused with one line naming the file and the key.
Positions are ``[north, east]`` metres in the local frame; the map file's path is relative to
the scenario file, or ``movingai:NAME.map`` for a Moving AI map the package ships.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from companion.core.polygon import ConvexPolygon
from companion.errors import ConfigError, MapFormatError
from companion.study.movingai import SCHEME, locate, parse_map
from companion.tomlfile import read_toml
from sim.px4_params import check
from sim.vehicle import Limits
from sim.world import Box, CellMap, Cylinder, Polygon, Shape, World

Position = tuple[float, float]
SHIPPED = Path(__file__).parent / "scenarios"
FLEETS = SHIPPED / "fleet"
"""Shipped fleet scenarios (``[[vehicles]]``), apart from the one-vehicle suite."""
STARTUP_S = 40.0
"""Allowed for connecting, arming and taking off before a scenario's time limit starts."""


class Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class VehicleKind(Spec):
    """What a vehicle is: its size and limits (a fleet's ``[vehicle]``, each one's default)."""

    altitude_m: float = Field(gt=0, le=500)
    radius_m: float = Field(0.4, gt=0, le=10)
    max_speed_mps: float = Field(3.0, gt=0, le=30)
    max_accel_mps2: float = Field(3.0, gt=0, le=20)
    max_climb_mps: float = Field(2.0, gt=0, le=10)
    max_descent_mps: float = Field(1.0, gt=0, le=10)
    max_yaw_rate_dps: float = Field(90.0, gt=0, le=720)

    def limits(self) -> Limits:
        return Limits(
            max_speed_mps=self.max_speed_mps,
            max_climb_mps=self.max_climb_mps,
            max_descent_mps=self.max_descent_mps,
            max_accel_mps2=self.max_accel_mps2,
            max_yaw_rate_rps=math.radians(self.max_yaw_rate_dps),
        )


class VehicleSpec(VehicleKind):
    start: Position


class GoalSpec(Spec):
    position: Position


class BoxSpec(Spec):
    kind: Literal["box"]
    center: Position
    size: tuple[Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)]]
    velocity: Position = (0.0, 0.0)


class CylinderSpec(Spec):
    kind: Literal["cylinder"]
    center: Position
    radius: float = Field(gt=0)
    velocity: Position = (0.0, 0.0)


class PolygonSpec(Spec):
    kind: Literal["polygon"]
    vertices: list[Position] = Field(min_length=3)

    @field_validator("vertices")
    @classmethod
    def _convex(cls, vertices: list[Position]) -> list[Position]:
        ConvexPolygon.from_vertices(vertices)  # raises ValueError with the reason
        return vertices


ObstacleSpec = Annotated[BoxSpec | CylinderSpec | PolygonSpec, Field(discriminator="kind")]


class WorldSpec(Spec):
    map: str | None = Field(None, min_length=1)
    """A ``.map`` file: relative to the scenario file, absolute, or ``movingai:NAME.map``."""
    resolution_m: float = Field(1.0, gt=0, le=100)


class SensorSpec(Spec):
    range_m: float = Field(15.0, gt=0, le=200)
    rate_hz: float = Field(10.0, gt=0, le=100)
    noise_m: float = Field(0.05, ge=0, le=5)
    dropout: float = Field(0.0, ge=0, lt=1)
    false_alarm_rate: float = Field(0.0, ge=0, le=100)
    latency_s: float = Field(0.02, ge=0, le=2)
    fov_deg: float = Field(360.0, gt=0, le=360)
    max_points: int = Field(400, ge=0, le=100_000)
    seed: int = Field(0, ge=0)
    ros: Literal["laser_scan", "point_cloud"] | None = None
    """Publish as a ROS 2 lidar instead (``sim/ros_sensor.py``): a LaserScan, or a PointCloud2."""
    ros_keys: Literal["rmw_zenoh", "bridge"] = "rmw_zenoh"
    """On rmw_zenoh's keys (with its attachment) or zenoh-bridge-ros2dds's."""
    mavlink: Literal["obstacle_distance", "distance_sensor"] | None = None
    """On the flight controller instead (``sim/autopilot_sensor.py``): the autopilot streams
    it to the companion as OBSTACLE_DISTANCE (a proximity sensor's 72 sectors) or
    DISTANCE_SENSOR (a rangefinder looking ahead)."""
    rays: int = Field(360, ge=8, le=4096)
    """The ROS lidar's (or the proximity sensor's) rays in a turn."""

    @model_validator(mode="after")
    def _one_transport(self) -> SensorSpec:
        if self.ros is not None and self.mavlink is not None:
            raise ValueError("a sensor is either a ROS 2 lidar (ros) or the autopilot's (mavlink)")
        return self


class FailureSpec(Spec):
    """A failure of the vehicle during the flight (``sim.autopilot.Failure``)."""

    kind: Literal["gps", "rc", "battery", "arm", "mode"]
    at_s: float = Field(ge=0, le=3600)
    """When it starts, on the autopilot's clock (from the simulator's start) [s]."""
    duration_s: float | None = Field(None, gt=0)
    """How long it lasts (none: to the end of the flight) [s]."""
    level: float = Field(0.06, ge=0, le=1)
    """``battery``: the charge it reads from then on (a fraction)."""
    mode: Literal["OFFBOARD", "HOLD", "POSCTL", "ALTCTL", "MANUAL", "RTL", "LAND"] = "OFFBOARD"
    """``mode``: the mode a switch to is refused."""


class AutopilotSpec(Spec):
    """The autopilot stub: PX4 parameters at boot, a radio, failures."""

    params: dict[str, float] = {}
    rc: bool = False
    """A radio link with a pilot not touching the sticks (MANUAL_CONTROL at 25 Hz)."""
    failures: list[FailureSpec] = []

    @field_validator("params")
    @classmethod
    def _known(cls, params: dict[str, float]) -> dict[str, float]:
        for name, value in params.items():
            why = check(name, value)
            if why:
                raise ValueError(why)
        return params


class Scenario(Spec):
    name: str = Field(min_length=1, max_length=64)
    time_limit_s: float = Field(gt=0, le=3600)
    vehicle: VehicleSpec
    goal: GoalSpec
    obstacles: list[ObstacleSpec] = []
    world: WorldSpec = WorldSpec()
    sensor: SensorSpec = SensorSpec()
    autopilot: AutopilotSpec = AutopilotSpec()


class MemberSpec(Spec):
    """One vehicle of a fleet (``[[vehicles]]``): where it starts and goes, what differs."""

    id: str = Field(min_length=1, max_length=32, pattern=r"^[A-Za-z0-9_-]+$")
    start: Position
    goal: Position
    radius_m: float | None = Field(None, gt=0, le=10)
    max_speed_mps: float | None = Field(None, gt=0, le=30)


class FleetScenario(Spec):
    """Many vehicles, each its own companion, in one world (``[[vehicles]]``)."""

    name: str = Field(min_length=1, max_length=64)
    time_limit_s: float = Field(gt=0, le=3600)
    vehicle: VehicleKind
    vehicles: list[MemberSpec] = Field(min_length=2, max_length=256)
    obstacles: list[ObstacleSpec] = []
    world: WorldSpec = WorldSpec()
    sensor: SensorSpec = SensorSpec()
    autopilot: AutopilotSpec = AutopilotSpec()

    @field_validator("vehicles")
    @classmethod
    def _distinct(cls, vehicles: list[MemberSpec]) -> list[MemberSpec]:
        ids = [v.id for v in vehicles]
        twice = sorted({i for i in ids if ids.count(i) > 1})
        if twice:
            raise ValueError(f"vehicle ids {twice} are used twice: each needs its own")
        return vehicles

    def members(self) -> list[Scenario]:
        """Each vehicle's own scenario: its start, goal and size in the shared world, its
        sensor seeded apart from the others'."""
        out = []
        for k, m in enumerate(self.vehicles):
            kind = self.vehicle.model_dump()
            for field in ("radius_m", "max_speed_mps"):
                if getattr(m, field) is not None:
                    kind[field] = getattr(m, field)
            out.append(
                Scenario(
                    name=f"{self.name}-{m.id}"[:64],
                    time_limit_s=self.time_limit_s,
                    vehicle=VehicleSpec(start=m.start, **kind),
                    goal=GoalSpec(position=m.goal),
                    obstacles=self.obstacles,
                    world=self.world,
                    sensor=self.sensor.model_copy(update={"seed": self.sensor.seed + k}),
                    autopilot=self.autopilot,
                )
            )
        return out


class ScenarioError(ConfigError):
    """A scenario file that cannot be flown; the message names the file and the key."""


def shape_of(spec: BoxSpec | CylinderSpec | PolygonSpec) -> Shape:
    if isinstance(spec, BoxSpec):
        return Box(spec.center, spec.size, spec.velocity)
    if isinstance(spec, CylinderSpec):
        return Cylinder(spec.center, spec.radius, spec.velocity)
    return Polygon(ConvexPolygon.from_vertices(spec.vertices))


def build_world(scenario: Scenario | FleetScenario, base: Path) -> World:
    """The true world of ``scenario``; ``base`` is the folder its map path is relative to."""
    cells = None
    if scenario.world.map is not None:
        path = locate(scenario.world.map, base)
        cells = CellMap(parse_map(path).blocked, scenario.world.resolution_m)
    return World(tuple(shape_of(o) for o in scenario.obstacles), cells)


def _key(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part not in ("box", "cylinder", "polygon"):  # discriminator tags add nothing
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def with_absolute_map(scenario: Scenario, base: Path) -> Scenario:
    """``scenario`` with a relative map path made absolute (``base`` is the folder it was
    relative to), so it can be rebuilt from anywhere (a flight log's header); a ``movingai:``
    name stays a name."""
    reference = scenario.world.map
    if reference is None or reference.startswith(SCHEME) or Path(reference).is_absolute():
        return scenario
    world = scenario.world.model_copy(update={"map": str((base / reference).resolve())})
    return scenario.model_copy(update={"world": world})


def load(path: Path) -> tuple[Scenario, World]:
    """Read and check a one-vehicle scenario file; raise :class:`ScenarioError` with one line."""
    scenario, world = load_any(path)
    if isinstance(scenario, FleetScenario):
        raise ScenarioError(f"{path}: a fleet ([[vehicles]]): fly it with companion sim --lockstep")
    return scenario, world


def load_any(path: Path) -> tuple[Scenario | FleetScenario, World]:
    """Read and check a scenario file, of one vehicle or of a fleet (``[[vehicles]]``)."""
    data = read_toml(path, ScenarioError)
    model = FleetScenario if isinstance(data, dict) and "vehicles" in data else Scenario
    try:
        scenario = model.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        key = _key(first["loc"])
        if first["type"] == "extra_forbidden":
            raise ScenarioError(f"{path}: unknown key '{key}'") from None
        if first["type"] == "missing":
            raise ScenarioError(f"{path}: missing key '{key}'") from None
        message = first["msg"].removeprefix("Value error, ")
        raise ScenarioError(f"{path}: {key} = {first.get('input')!r}: {message}") from None
    try:
        world = build_world(scenario, path.parent)
    except MapFormatError as exc:
        raise ScenarioError(f"{path}: world.map: {exc}") from None
    members = scenario.members() if isinstance(scenario, FleetScenario) else [scenario]
    for k, member in enumerate(members):
        where = f"vehicles[{k}]." if isinstance(scenario, FleetScenario) else ""
        for name, point in (
            (f"{where or 'vehicle.'}start", member.vehicle.start),
            (f"{where}goal" if where else "goal.position", member.goal.position),
        ):
            clearance = world.clearance(point, 0.0)
            if clearance < member.vehicle.radius_m:
                raise ScenarioError(
                    f"{path}: {name} = {list(point)} is inside or within "
                    f"{'its radius' if where else 'vehicle.radius_m'} "
                    f"({member.vehicle.radius_m} m) of an obstacle (clearance {clearance:.2f} m)"
                )
    for a, b in itertools.combinations(members, 2):
        for end in ("start", "goal"):
            pa, pb = ((m.vehicle.start if end == "start" else m.goal.position) for m in (a, b))
            gap = math.dist(pa, pb) - a.vehicle.radius_m - b.vehicle.radius_m
            if gap < 0:
                raise ScenarioError(
                    f"{path}: vehicles {a.name} and {b.name} overlap at their {end} "
                    f"({list(pa)} and {list(pb)}): move one of them"
                )
    return scenario, world


def resolve(name_or_path: str) -> Path:
    """A shipped scenario by name (``u-trap``) or a file path."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or candidate.exists():
        return candidate
    for folder in (SHIPPED, FLEETS):
        shipped = folder / f"{name_or_path}.toml"
        if shipped.is_file():
            return shipped
    names = ", ".join(sorted(p.stem for p in [*SHIPPED.glob("*.toml"), *FLEETS.glob("*.toml")]))
    raise ScenarioError(f"no scenario '{name_or_path}': give a .toml file or one of {names}")
