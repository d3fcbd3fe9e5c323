"""One control tick, pure: tracks and evidence in, a governed setpoint and its reasons out.

The daemon calls :meth:`Pipeline.tick` at its fixed rate with the latest vehicle state and
perception; a lockstep run calls the same thing on a simulated clock. Stale obstacle data is a
value here, not an exception: older than ``slow_after_s`` the speed is halved
(``obstacles_stale``), older than ``hold_after_s`` the vehicle brakes and holds
(``obstacles_lost``), so it never flies on old information.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from pydantic import Field

from companion.core.compiled import compiled
from companion.core.descent import PlannerConfig
from companion.core.governor import FreeDistance, GovernorConfig, govern
from companion.core.navigator import Decision, Navigator, NavigatorConfig
from companion.core.rolling_grid import Footprints, GridConfig, RollingGrid
from companion.core.section import Section
from companion.core.types import Evidence, Geofence, Setpoint, Tracks, VehicleState

Vector3 = npt.NDArray[np.float64]


class StalenessConfig(Section):
    """What the vehicle does when obstacle data stops arriving."""

    slow_after_s: float = Field(0.5, gt=0, description="older data halves the speed [s]")
    hold_after_s: float = Field(1.0, gt=0, description="older data brakes and holds [s]")
    slow_factor: float = Field(0.5, gt=0, le=1, description="speed kept while stale [-]")
    position_timeout_s: float = Field(
        0.5, gt=0, le=10, description="no position for this long brakes and holds [s]"
    )


@dataclass(frozen=True)
class Tick:
    setpoint: Setpoint
    reasons: tuple[str, ...]
    decision: Decision | None
    occupancy: npt.NDArray[np.bool_]
    origin: tuple[int, int] = (0, 0)
    """World cell of ``occupancy[0, 0]`` (the window rolls after the tick)."""


@dataclass
class Pipeline:
    grid: RollingGrid
    navigator: Navigator
    governor: GovernorConfig
    staleness: StalenessConfig
    altitude_m: float
    dt: float
    geofence: Geofence | None = None
    last_velocity: Vector3 = field(default_factory=lambda: np.zeros(3))
    last_tick_s: float = -math.inf

    @classmethod
    def build(
        cls,
        grid: GridConfig,
        navigator: NavigatorConfig,
        governor: GovernorConfig,
        staleness: StalenessConfig,
        radius_m: float,
        altitude_m: float,
        rate_hz: float,
        geofence: Geofence | None = None,
        planner: PlannerConfig | None = None,
    ) -> Pipeline:
        return cls(
            RollingGrid(grid, radius_m, geofence),
            Navigator(navigator, planner or PlannerConfig()),
            governor,
            staleness,
            altitude_m,
            1.0 / rate_hz,
            geofence,
        )

    def tick(
        self,
        state: VehicleState,
        tracks: Tracks,
        evidence: Sequence[Evidence],
        goal: tuple[float, float] | None,
        data_age_s: float,
        now: float,
        following: bool = True,
    ) -> Tick:
        """The setpoint for this tick; ``goal`` None holds where the vehicle is.

        ``following``: the autopilot flies these setpoints (it is in OFFBOARD). Until it does
        (the warm-up's stream, a refused or lost OFFBOARD), the change of velocity is limited
        from the vehicle's own, not from the last setpoint: a stream that ramped up to cruise
        while the vehicle hovered handed OFFBOARD a step to 2 m/s (PX4 flies a velocity step
        at the tilt limit), and a new flight began from the last one's velocity."""
        position = state.position
        self.grid.recentre(float(position[0]), float(position[1]))
        self.grid.remember_points(evidence)
        footprints = self.grid.footprints(tracks)
        occupancy = self.grid.occupancy(footprints, now)
        decision = None
        lost = data_age_s > self.staleness.hold_after_s
        if lost or goal is None:  # hold where it is
            where = np.array([position[0], position[1], -self.altitude_m])
            candidate = Setpoint(where, np.zeros(3), state.yaw)
            reasons = ["obstacles_lost"] if lost else []
        else:
            decision = self.navigator.decide(
                self.grid, occupancy, position, state.yaw, goal, self.altitude_m, now, self.dt
            )
            self.grid.remember_virtual(decision.virtual, now)
            candidate = decision.setpoint
            reasons = list(decision.reasons)
            if data_age_s > self.staleness.slow_after_s:
                candidate = Setpoint(
                    candidate.position,
                    candidate.velocity * self.staleness.slow_factor,
                    candidate.yaw,
                )
                reasons.append("obstacles_stale")
        top = self.governor.max_speed_mps
        reach = top * top / (2.0 * self.governor.max_accel_mps2) + self.governor.braking_margin_m
        free = free_distance_of(self.grid, occupancy, reach + self.grid.resolution, footprints, now)
        since_last = min(now - self.last_tick_s, self.dt)  # an early tick's, or one tick
        self.last_tick_s = now
        if not following:
            self.last_velocity = np.where(np.isfinite(state.velocity), state.velocity, 0.0)
        governed = govern(
            candidate,
            position,
            self.last_velocity,
            free,
            self.governor,
            self.dt,
            self.geofence,
            since_last,
        )
        self.last_velocity = governed.setpoint.velocity
        reasons += governed.reasons
        return Tick(governed.setpoint, tuple(reasons), decision, occupancy, self.grid.origin)


CREEP_M = 0.03
"""The free distance a step away from an obstacle the vehicle touches is allowed [m]."""


def free_distance_of(
    grid: RollingGrid,
    occupancy: npt.NDArray[np.bool_],
    reach_m: float,
    tracks: Footprints,
    now: float,
) -> FreeDistance:
    """``free(n, e, dn, de)``: metres free ahead, sampling the occupancy every half cell out to
    ``reach_m`` (beyond it nothing can matter this tick).

    From inside the inflated margin (not a collision: closer than radius + margin), the
    occupancy around is all blocked, so each obstacle is judged apart (each track's footprint
    as painted, the remembered points), not by the depth into the inflated blob, which merges
    several obstacles into one and so can look outward towards one of them: free is as far as
    the vehicle can go, up to two cells, before a point nearer some obstacle than now and
    inside its margin (so into a margin it is not in yet, or deeper into one it is in). The
    whole allowance is looked along: looking one cell ahead while allowing two, a vehicle in a
    neighbour's painted intent flew on at 1.7 m/s towards a tree's margin and braked too late
    (forest-50's v016). And free is at most the clearance left before contact with the
    nearest real obstacle (a sensor's track where it is now, or a point) whose margin the
    vehicle is in: a way allowed this tick may be refused the next, and the speed must stop
    within what is left. Touching, a way out creeps, at the speed that stops within
    ``CREEP_M``.
    """
    distances, within = sample_distances(grid.resolution, reach_m)
    window = np.ascontiguousarray(occupancy)
    lazy: dict[str, npt.NDArray[Any]] = {}

    def to_points(at: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Distance from the cell of each point of ``at`` (P, 2) to the nearest cell of a
        remembered point, centre to centre [m]: a distance transform's value, for the few
        cells asked (the whole window's transform was a tick's p99)."""
        x, y, inside = grid.to_cells(at)
        return _to_nearest(x, y, inside, lazy["points"], grid.resolution)

    def free(north: float, east: float, dn: float, de: float) -> float:
        x, y = grid.to_cell(north, east)
        if grid.inside((x, y)) and occupancy[y, x]:
            if "points" not in lazy:  # only here, and once per tick
                lazy["points"] = grid.point_cells(now)
                lazy["painted"] = np.append(tracks.growth, grid.inflation_m)
                lazy["still"] = np.zeros_like(tracks.sweep)
                lazy["real"] = np.append(~tracks.intent, True)
            at = np.array([(north, east), *((north + dn * d, east + de * d) for d in within)])
            d = np.column_stack((clearances(tracks, tracks.sweep, at), to_points(at)))
            here, there, painted = d[0], d[1:], lazy["painted"]
            blocked = ((there < here) & (there <= painted)).any(axis=1)
            first = int(np.argmax(blocked)) if blocked.any() else len(within)
            if first == 0:
                return 0.0
            real = lazy["real"] & (here <= painted)
            now_clear = np.append(clearances(tracks, lazy["still"], at[:1])[0], here[-1])
            left = float(np.min(now_clear[real], initial=np.inf)) - grid.radius
            return min(float(within[first - 1]), max(left, CREEP_M))
        ox, oy = grid.origin
        first = _first_occupied(window, distances, north, east, dn, de, grid.resolution, ox, oy)
        return float(distances[first - 1]) if first > 0 else 0.0

    return free


@compiled("float64[::1](int64[::1], int64[::1], boolean[::1], int64[:, ::1], float64)")
def _to_nearest(
    x: npt.NDArray[np.int64],
    y: npt.NDArray[np.int64],
    inside: npt.NDArray[np.bool_],
    cells: npt.NDArray[np.int64],
    resolution: float,
) -> npt.NDArray[np.float64]:
    """For each window cell ``(x, y)`` inside the window, the distance to the nearest of
    ``cells`` (rows, columns), centre to centre [m]; inf for the others, or with none: the
    squared distances in integers, as numpy's arrays of every pair made them (those arrays
    were most of a tick in a margin)."""
    out = np.full(x.shape[0], np.inf)
    if cells.shape[1] == 0:
        return out
    for i in range(x.shape[0]):
        if not inside[i]:
            continue
        nearest = -1
        for k in range(cells.shape[1]):
            dx, dy = x[i] - cells[1, k], y[i] - cells[0, k]
            squared = dx * dx + dy * dy
            if nearest < 0 or squared < nearest:
                nearest = squared
        out[i] = math.sqrt(nearest) * resolution
    return out


@functools.lru_cache(maxsize=8)
def sample_distances(
    resolution: float, reach_m: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Where :func:`free_distance_of` samples: every half cell out to ``reach_m``, and those
    within two cells, read-only. The same every tick while the resolution and the governor's
    limits are: three numpy calls a tick made the same numbers again."""
    step = resolution / 2
    distances = np.arange(step, reach_m + step, step)
    within = distances[distances <= 2.0 * resolution + 1e-9]
    distances.flags.writeable = within.flags.writeable = False
    return distances, within


@compiled(
    "int64(boolean[:, ::1], Array(float64, 1, 'C', readonly=True), float64, float64, float64,"
    " float64, float64, int64, int64)"
)
def _first_occupied(
    occupancy: npt.NDArray[np.bool_],
    distances: npt.NDArray[np.float64],
    north: float,
    east: float,
    dn: float,
    de: float,
    resolution: float,
    ox: int,
    oy: int,
) -> int:
    """The index of the first of ``distances`` along ``(dn, de)`` from ``(north, east)`` that
    lies on an occupied cell of the window (its origin the world cell ``(ox, oy)``), or their
    count: the ray the governor brakes for every tick, as :meth:`RollingGrid.to_cells` places
    points (numpy's arrays of it were 40 us of glue for a microsecond's work)."""
    height, width = occupancy.shape
    count: int = distances.shape[0]
    for k in range(count):
        x = int(np.floor((east + de * distances[k]) / resolution)) - ox
        y = int(np.floor((north + dn * distances[k]) / resolution)) - oy
        if 0 <= x < width and 0 <= y < height and occupancy[y, x]:
            return k
    return count


def clearances(
    tracks: Footprints, sweeps: npt.NDArray[np.float64], at: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Signed distance from each point of ``at`` (P, 2) to each track's footprint swept along
    ``sweeps`` (``tracks.sweep`` as it is painted, or none): a disc's or an axis-aligned box's,
    from the nearest point of its sweep [m], (P, T)."""
    d = at[:, None, :] - tracks.position
    length2 = np.maximum((sweeps**2).sum(axis=1), 1e-12)
    u = np.clip((d * sweeps).sum(axis=2) / length2, 0.0, 1.0)
    off = d - u[:, :, None] * sweeps
    half = tracks.half
    q = np.abs(off) - half
    out = np.maximum(q, 0.0)
    boxed = np.hypot(out[..., 0], out[..., 1]) + np.minimum(q.max(axis=2), 0.0)
    round_ = np.hypot(off[..., 0], off[..., 1]) - half[:, 0]
    return np.asarray(np.where(tracks.circle, round_, boxed), dtype=np.float64)
