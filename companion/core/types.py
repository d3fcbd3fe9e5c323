"""The small typed values that cross the core's stages, units in their names (SI, NED).

Kept apart from the stages that transform them, so a stage's module is only its verb.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

Vector3 = npt.NDArray[np.float64]
FloatArray = npt.NDArray[np.float64]


def all_finite(values: FloatArray) -> bool:
    """Whether every value of a short array is finite: in Python floats, where numpy's
    ``np.all(np.isfinite(...))`` costs 4 us of dispatch for three values (several a tick)."""
    return all(map(math.isfinite, values.ravel().tolist()))


@dataclass(frozen=True)
class Setpoint:
    """Position + velocity feed-forward in local NED, yaw [rad]."""

    position: Vector3
    velocity: Vector3
    yaw: float

    @classmethod
    def brake(cls, position: Vector3, yaw: float) -> Setpoint:
        return cls(np.asarray(position, dtype=np.float64).copy(), np.zeros(3), yaw)

    def finite(self) -> bool:
        return all_finite(self.position) and all_finite(self.velocity) and math.isfinite(self.yaw)


@dataclass(frozen=True)
class VehicleState:
    position: Vector3
    velocity: Vector3
    yaw: float


@dataclass(frozen=True)
class Telemetry:
    """What the autopilot last said, stamped on the core's clock when it arrived."""

    position: Vector3
    """NED [m]; NaN until the autopilot has said."""
    velocity: Vector3
    yaw: float
    armed: bool
    flight_mode: str
    in_air: bool
    healthy: bool
    connected: bool
    stamp_s: float = -math.inf
    """When the last position arrived (a lost estimate stops it)."""
    battery: float = math.nan
    """The charge left, a fraction; NaN until said."""
    notice: str = ""
    """The autopilot's latest warning (a STATUSTEXT at WARNING or worse)..."""
    notice_stamp_s: float = -math.inf
    """...and when it arrived."""

    @classmethod
    def unknown(cls) -> Telemetry:
        """Before anything arrived: no position, disconnected."""
        return cls(np.full(3, np.nan), np.zeros(3), 0.0, False, "UNKNOWN", False, False, False)

    @property
    def altitude_m(self) -> float:
        return float(-self.position[2]) if math.isfinite(self.position[2]) else 0.0

    @functools.cached_property
    def has_position(self) -> bool:
        """Once per sample: a tick asks about ten times (5 % of a tick as a property)."""
        return all_finite(self.position)

    @property
    def state(self) -> VehicleState:
        return VehicleState(self.position, self.velocity, self.yaw)


@dataclass(frozen=True)
class Geofence:
    """An axis-aligned box the vehicle must stay inside, [north, east] metres."""

    north_min: float
    north_max: float
    east_min: float
    east_max: float

    def contains(self, north: float, east: float, margin: float = 0.0) -> bool:
        return (
            self.north_min + margin <= north <= self.north_max - margin
            and self.east_min + margin <= east <= self.east_max - margin
        )

    def clamp(self, north: float, east: float, margin: float = 0.0) -> tuple[float, float]:
        return (
            min(max(north, self.north_min + margin), self.north_max - margin),
            min(max(east, self.east_min + margin), self.east_max - margin),
        )


@dataclass(frozen=True)
class Evidence:
    """Surface points of one report."""

    source: str
    stamp_s: float
    points_m: tuple[tuple[float, float], ...]


class TrackEstimate(NamedTuple):
    """A track predicted to a moment: what the planner paints. Immutable like the other values
    here, a named tuple because the tracker makes a hundred every tick (a frozen dataclass
    costs ten times as much to build)."""

    id: int
    position_m: tuple[float, float]
    velocity_mps: tuple[float, float]
    covariance: FloatArray
    """4 x 4, state ``[n, e, vn, ve]``."""
    size_m: tuple[float, float]
    shape: str
    confirmed: bool
    age_s: float
    hits: int
    sources: tuple[str, ...]
    stamp_s: float
    sweep_m: tuple[float, float] | None = None
    """Painted along this displacement from its position (a neighbour's intent, or (0, 0): its
    disc alone); None: along its velocity to the prediction horizon, if it moves."""
