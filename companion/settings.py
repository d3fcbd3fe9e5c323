"""The daemon's configuration: one TOML file, one table per component, environment overrides.

``COMPANION_<SECTION>__<KEY>=value`` overrides ``[section] key`` (the value read as a TOML value,
else as a string), e.g. ``COMPANION_MAVLINK__URL=udpin://0.0.0.0:14541``. A bad value stops
start-up with one line naming the key, the value and what is allowed.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import Field, model_validator

from companion.config import ConfigError, PlannerConfig, Section, read_toml, validate
from companion.governor import GovernorConfig
from companion.ingest import IngestConfig
from companion.navigator import NavigatorConfig
from companion.pipeline import Pipeline, StalenessConfig
from companion.rolling_grid import Geofence, GridConfig
from companion.tracker import TrackerConfig
from companion.zenoh_session import ZenohConfig

ENV_PREFIX = "COMPANION_"


class VehicleSection(Section):
    """Who this vehicle is and how big it is."""

    id: str = Field("drone0", pattern=r"^[A-Za-z0-9_-]+$", description="vehicle id in the keys")
    prefix: str = Field("fleet", pattern=r"^[A-Za-z0-9_/-]+$", description="key prefix")
    radius_m: float = Field(0.4, gt=0, le=10, description="radius of the vehicle's disc [m]")
    altitude_m: float = Field(5.0, gt=0, le=500, description="flight altitude above home [m]")
    auto_arm: bool = Field(
        False, description="arm and take off by itself when a goal is set (the simulator does)"
    )


class MavlinkSection(Section):
    """The autopilot link (MAVSDK 4)."""

    url: str = Field("udpin://0.0.0.0:14540", description="MAVSDK connection URL")
    connect_timeout_s: float = Field(10.0, gt=0, description="wait for the autopilot [s]")


class ControlSection(Section):
    """The control loop."""

    rate_hz: float = Field(20.0, gt=0, le=200, description="control ticks per second [Hz]")
    stall_s: float = Field(
        0.25, gt=0, description="a tick this late is a stall: a brake setpoint goes out [s]"
    )
    status_period_s: float = Field(1.0, gt=0, description="status published every [s]")


class GeofenceSection(Section):
    """An axis-aligned box the vehicle stays inside, local frame [m]."""

    north_min: float = Field(-1_000.0, description="southern edge [m]")
    north_max: float = Field(1_000.0, description="northern edge [m]")
    east_min: float = Field(-1_000.0, description="western edge [m]")
    east_max: float = Field(1_000.0, description="eastern edge [m]")

    @model_validator(mode="after")
    def _ordered(self) -> GeofenceSection:
        if self.north_min >= self.north_max or self.east_min >= self.east_max:
            raise ValueError("the geofence needs north_min < north_max and east_min < east_max")
        return self

    def fence(self) -> Geofence:
        return Geofence(self.north_min, self.north_max, self.east_min, self.east_max)


class MissionSection(Section):
    """A goal to fly to at start-up (else one arrives on ``<prefix>/<id>/cmd/goal``)."""

    goal: tuple[float, float] | None = Field(None, description="[north, east] [m]")


class CompanionConfig(Section):
    vehicle: VehicleSection = VehicleSection()
    mavlink: MavlinkSection = MavlinkSection()
    zenoh: ZenohConfig = ZenohConfig()
    control: ControlSection = ControlSection()
    grid: GridConfig = GridConfig()
    navigator: NavigatorConfig = NavigatorConfig()
    governor: GovernorConfig = GovernorConfig()
    staleness: StalenessConfig = StalenessConfig()
    geofence: GeofenceSection = GeofenceSection()
    ingest: IngestConfig = IngestConfig()
    tracker: TrackerConfig = TrackerConfig()
    planner: PlannerConfig = PlannerConfig()
    mission: MissionSection = MissionSection()


def build_pipeline(c: CompanionConfig) -> Pipeline:
    """The control tick's stages as the configuration describes them."""
    return Pipeline.build(
        c.grid,
        c.navigator,
        c.governor,
        c.staleness,
        c.vehicle.radius_m,
        c.vehicle.altitude_m,
        c.control.rate_hz,
        c.geofence.fence(),
        c.planner,
    )


def _env_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def with_environment(data: dict[str, Any], environ: Mapping[str, str]) -> dict[str, Any]:
    """``data`` with every ``COMPANION_<SECTION>__<KEY>`` variable applied."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for name, value in environ.items():
        if not name.startswith(ENV_PREFIX) or "__" not in name:
            continue
        section, _, key = name[len(ENV_PREFIX) :].lower().partition("__")
        table = out.setdefault(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{name}: [{section}] is not a table")
        table[key] = _env_value(value)
    return out


def load(path: Path, environ: Mapping[str, str] | None = None) -> CompanionConfig:
    """Read, override from the environment, check."""
    merged = with_environment(read_toml(path), os.environ if environ is None else environ)
    return validate(CompanionConfig, merged, str(path))
