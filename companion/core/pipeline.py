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

import numpy as np
import numpy.typing as npt
from pydantic import Field

from companion.core.compiled import compiled, inlined
from companion.core.descent import PlannerConfig
from companion.core.footprint import footprint_distance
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
    lazy: list[npt.NDArray[np.int64]] = []

    def free(north: float, east: float, dn: float, de: float) -> float:
        x, y = grid.to_cell(north, east)
        ox, oy = grid.origin
        if grid.inside((x, y)) and occupancy[y, x]:
            if not lazy:  # only here, and once per tick
                lazy.append(grid.point_cells(now))
            return _free_in_margin(
                tracks.position,
                tracks.half,
                tracks.circle,
                tracks.sweep,
                tracks.intent,
                tracks.growth,
                lazy[0],
                within,
                np.array([north, east, dn, de, grid.resolution, grid.inflation_m, grid.radius]),
                np.array([ox, oy, grid.cells]),
            )
        first = _first_occupied(window, distances, north, east, dn, de, grid.resolution, ox, oy)
        return float(distances[first - 1]) if first > 0 else 0.0

    return free


@inlined
def _to_nearest(
    north: float,
    east: float,
    cells: npt.NDArray[np.int64],
    resolution: float,
    window: npt.NDArray[np.int64],
) -> float:
    """From the cell of ``(north, east)`` (:meth:`RollingGrid.to_cells`' cell) to the nearest
    of ``cells`` (rows, columns), centre to centre [m]: a distance transform's value, for the
    few cells asked (the whole window's transform was a tick's p99); inf outside the window,
    or with none."""
    x = int(np.floor(east / resolution)) - window[0]
    y = int(np.floor(north / resolution)) - window[1]
    if cells.shape[1] == 0 or not (0 <= x < window[2] and 0 <= y < window[2]):
        return np.inf
    nearest = -1
    for k in range(cells.shape[1]):
        dx, dy = x - cells[1, k], y - cells[0, k]
        squared = dx * dx + dy * dy
        if nearest < 0 or squared < nearest:
            nearest = squared
    return math.sqrt(nearest) * resolution


@compiled(
    "float64(float64[:, :], float64[:, :], boolean[:], float64[:, :], boolean[:], float64[:],"
    " int64[:, ::1], Array(float64, 1, 'C', readonly=True), float64[::1], int64[::1])"
)
def _free_in_margin(
    position: npt.NDArray[np.float64],
    half: npt.NDArray[np.float64],
    circle: npt.NDArray[np.bool_],
    sweep: npt.NDArray[np.float64],
    intent: npt.NDArray[np.bool_],
    growth: npt.NDArray[np.float64],
    points: npt.NDArray[np.int64],
    within: npt.NDArray[np.float64],
    where: npt.NDArray[np.float64],
    window: npt.NDArray[np.int64],
) -> float:
    """:func:`free_distance_of` from inside the margin, the tracks' footprints (``position`` to
    ``growth``, :class:`Footprints`' columns) and the remembered ``points`` (rows, columns) each
    judged apart; ``where`` is ``north, east, dn, de``, the resolution, the inflation and the
    radius, ``window`` its origin's world cell and its side. The obstacles' clearances at the
    vehicle and at each of ``within`` ahead: a column each, the points' last. In numpy this
    was two dozen calls on arrays of a few rows, 0.3 ms a tick in a margin."""
    north, east, dn, de, resolution, inflation, radius = where
    tracks, ahead = position.shape[0], within.shape[0]
    clearance = np.empty((ahead + 1, tracks + 1))
    for p in range(ahead + 1):
        n = north if p == 0 else north + dn * within[p - 1]
        e = east if p == 0 else east + de * within[p - 1]
        for k in range(tracks):
            pn, pe, hn, he = position[k, 0], position[k, 1], half[k, 0], half[k, 1]
            sn, se = sweep[k, 0], sweep[k, 1]
            clearance[p, k] = footprint_distance(n, e, pn, pe, sn, se, hn, he, circle[k])
        clearance[p, tracks] = _to_nearest(n, e, points, resolution, window)
    here = clearance[0]
    first = ahead  # the first point ahead nearer some obstacle than now and inside its margin
    for p in range(ahead, 0, -1):  # from the far end: the last one found is the first
        for k in range(tracks + 1):
            painted = growth[k] if k < tracks else inflation
            if clearance[p, k] < here[k] and clearance[p, k] <= painted:
                first = p - 1
    if first == 0:
        return 0.0
    left = np.inf  # before contact with the nearest real obstacle whose margin it is in
    for k in range(tracks):
        if not intent[k] and here[k] <= growth[k]:
            pn, pe, hn, he = position[k, 0], position[k, 1], half[k, 0], half[k, 1]
            still = footprint_distance(north, east, pn, pe, 0.0, 0.0, hn, he, circle[k])
            left = min(left, still)
    if here[tracks] <= inflation:
        left = min(left, here[tracks])
    return min(within[first - 1], max(left - radius, CREEP_M))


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
