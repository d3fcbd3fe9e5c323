"""The small typed values that cross the core's stages, units in their names (SI, NED).

Kept apart from the stages that transform them, so a stage's module is only its verb.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any, NamedTuple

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
    """One track predicted to a moment: a row of :class:`Tracks`, for what reads one track at a
    time (a view, a test, a neighbour's disc before it joins the table)."""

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


BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class Tracks:
    """Tracks predicted to one moment as columns, row ``k`` for track ``k``: what the planner
    paints, the record keeps and a view draws. The tracker's filters and lives are columns
    already, so these are its arrays, not a named tuple a track taken apart again for every
    use (building 26 and reading them back was 6 % of a lockstep forest flight)."""

    stamp_s: float
    id: IntArray
    position: FloatArray
    """(T, 2) north, east [m]"""
    velocity: FloatArray
    """(T, 2) [m/s]"""
    covariance: FloatArray
    """(T, 4, 4), state ``[n, e, vn, ve]``"""
    size: FloatArray
    """(T, 2) [m]"""
    circle: BoolArray
    """a ``circle`` footprint (of diameter its first size), else a ``box``"""
    confirmed: BoolArray
    age_s: FloatArray
    hits: IntArray
    sources: tuple[tuple[str, ...], ...]
    sweep: FloatArray
    """(T, 2): painted along this displacement where ``intent`` (a neighbour's, or (0, 0): its
    disc alone); elsewhere along its velocity to the prediction horizon, if it moves"""
    intent: BoolArray

    def __len__(self) -> int:
        return len(self.id)

    @classmethod
    def of(cls, estimates: Sequence[TrackEstimate], stamp_s: float) -> Tracks:
        """The table of ``estimates``, predicted to ``stamp_s``."""
        n = len(estimates)

        def column(values: Iterable[object], dtype: type, *shape: int) -> npt.NDArray[Any]:
            return np.array(list(values), dtype=dtype).reshape(n, *shape)

        return cls(
            stamp_s,
            column((t.id for t in estimates), np.int64),
            column((t.position_m for t in estimates), np.float64, 2),
            column((t.velocity_mps for t in estimates), np.float64, 2),
            column((t.covariance for t in estimates), np.float64, 4, 4),
            column((t.size_m for t in estimates), np.float64, 2),
            column((t.shape == "circle" for t in estimates), np.bool_),
            column((t.confirmed for t in estimates), np.bool_),
            column((t.age_s for t in estimates), np.float64),
            column((t.hits for t in estimates), np.int64),
            tuple(t.sources for t in estimates),
            column((t.sweep_m or (0.0, 0.0) for t in estimates), np.float64, 2),
            column((t.sweep_m is not None for t in estimates), np.bool_),
        )

    @classmethod
    def none(cls, stamp_s: float) -> Tracks:
        """The table of no track at ``stamp_s``, its columns made once and shared."""
        return cls(stamp_s, *_NO_TRACK_COLUMNS)

    def estimates(self) -> list[TrackEstimate]:
        """The rows, one named tuple each: Python's numbers, a 4 x 4 array's covariance."""
        return [
            TrackEstimate(
                i,
                (n, e),
                (vn, ve),
                cov,
                (a, b),
                "circle" if c else "box",
                ok,
                age,
                hits,
                seen,
                self.stamp_s,
                sweep if intent else None,
            )
            for i, (n, e), (vn, ve), cov, (a, b), c, ok, age, hits, seen, sweep, intent in zip(
                self.id.tolist(),
                self.position.tolist(),
                self.velocity.tolist(),
                self.covariance,
                self.size.tolist(),
                self.circle.tolist(),
                self.confirmed.tolist(),
                self.age_s.tolist(),
                self.hits.tolist(),
                self.sources,
                map(tuple, self.sweep.tolist()),
                self.intent.tolist(),
                strict=True,
            )
        ]

    def joined(self, other: Tracks) -> Tracks:
        """These rows, then ``other``'s (predicted to the same moment)."""

        def both(name: str) -> Any:
            mine, theirs = getattr(self, name), getattr(other, name)
            return np.concatenate((mine, theirs)) if isinstance(mine, np.ndarray) else mine + theirs

        return replace(self, **{f.name: both(f.name) for f in fields(self)[1:]})


_NO_TRACK_COLUMNS: tuple[Any, ...] = tuple(
    getattr(Tracks.of((), 0.0), name) for name in Tracks.__dataclass_fields__ if name != "stamp_s"
)
"""The columns of :meth:`Tracks.none`: empty, so nothing can change them for another tick (a
read-only flag would keep them from the kernels' signatures)."""
