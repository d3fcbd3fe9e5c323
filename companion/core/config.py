"""The core's whole configuration: one section per component, everything the core is built from.

The daemon's file (``companion/shell/config.py``) adds the links to this; lockstep flies the same
file. A TOML table per section (``[navigator]``, ``[planner.descent]``, ...).
"""

from __future__ import annotations

from pydantic import Field, model_validator

from companion.core.command import CommandConfig
from companion.core.descent import DescentConfig, PlannerConfig
from companion.core.fleet import CELL_WORD, FleetSection
from companion.core.governor import GovernorConfig
from companion.core.ingest import IngestConfig
from companion.core.navigator import NavigatorConfig
from companion.core.pipeline import StalenessConfig
from companion.core.rolling_grid import GridConfig
from companion.core.ros import RosSection
from companion.core.section import Section
from companion.core.tracker import TrackerConfig
from companion.core.types import Geofence

NAVIGATION_BUDGETS = DescentConfig(max_steps=3000, max_virtual_obstacles=400)
"""The descent's budgets per control tick: a window's worth, not a whole map's."""


class VehicleSection(Section):
    """Who this vehicle is and how big it is."""

    id: str = Field("drone0", pattern=r"^[A-Za-z0-9_-]+$", description="vehicle id in the keys")
    prefix: str = Field("fleet", pattern=r"^[A-Za-z0-9_/-]+$", description="key prefix")
    radius_m: float = Field(0.4, gt=0, le=10, description="radius of the vehicle's disc [m]")
    altitude_m: float = Field(5.0, gt=0, le=500, description="flight altitude above home [m]")
    auto_arm: bool = Field(
        False, description="arm and take off by itself when a goal is set (the simulator does)"
    )


class ControlSection(Section):
    """The control loop."""

    rate_hz: float = Field(20.0, gt=0, le=200, description="control ticks per second [Hz]")
    early_ticks: bool = Field(
        True,
        description="a report arriving between ticks brings the next tick forward to it "
        "(no sooner than half a period after the last)",
    )
    stall_s: float = Field(
        0.25, gt=0, description="a tick this late is a stall: a brake setpoint goes out [s]"
    )
    status_period_s: float = Field(1.0, gt=0, description="status published every [s]")
    state_period_s: float = Field(0.1, gt=0, description="state and tracks published every [s]")
    offboard_warmup_s: float = Field(
        1.2,
        ge=0,
        le=10,
        description="setpoints stream this long before OFFBOARD is asked (PX4's guide: more "
        "than a second, though its offboardCheck.cpp needs only a fresh one) [s]",
    )
    stop_timeout_s: float = Field(
        3.0, gt=0, le=60, description="on stop, wait this long for HOLD to be confirmed [s]"
    )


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
    """A goal to fly to at start-up (else one arrives on ``<prefix>/<id>/cmd/<principal>/goal``)."""

    goal: tuple[float, float] | None = Field(None, description="[north, east] [m]")


class CoreConfig(Section):
    vehicle: VehicleSection = VehicleSection()
    control: ControlSection = ControlSection()
    grid: GridConfig = GridConfig()
    navigator: NavigatorConfig = NavigatorConfig()
    governor: GovernorConfig = GovernorConfig()
    staleness: StalenessConfig = StalenessConfig()
    geofence: GeofenceSection = GeofenceSection()
    ingest: IngestConfig = IngestConfig()
    ros: RosSection = RosSection()
    tracker: TrackerConfig = TrackerConfig()
    planner: PlannerConfig = PlannerConfig(descent=NAVIGATION_BUDGETS)
    mission: MissionSection = MissionSection()
    command: CommandConfig = CommandConfig()
    fleet: FleetSection = FleetSection()

    @model_validator(mode="after")
    def _goal_inside_the_fence(self) -> CoreConfig:
        goal = self.mission.goal
        if goal is not None and not self.geofence.fence().contains(*goal):
            raise ValueError(f"mission.goal {list(goal)} is outside the geofence")
        return self

    @model_validator(mode="after")
    def _fleet_hears_the_window(self) -> CoreConfig:
        if not self.fleet.enabled:
            return self
        if self.vehicle.id == CELL_WORD:
            raise ValueError(f"vehicle.id '{CELL_WORD}' is the fleet's key level: pick another")
        if self.fleet.cell_m < self.grid.size_m / 2:
            raise ValueError(
                f"fleet.cell_m {self.fleet.cell_m} is less than half grid.size_m "
                f"({self.grid.size_m}): neighbours inside the window would go unheard"
            )
        return self
