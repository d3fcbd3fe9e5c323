"""The rolling local grid: a vehicle-centred window anchored to world cells.

World cell ``(i, j)`` covers east ``[i, i+1) r`` and north ``[j, j+1) r`` (``r`` the resolution); in
the window, array index ``[y, x]`` is world cell ``(origin_x + x, origin_y + y)``, so the planner's
``x`` is east and ``y`` is north. When the vehicle crosses a cell the origin snaps by whole cells
and the remembered point evidence, stamped, is shifted with numpy slices, keeping the overlap and
clearing what entered (Nav2's ``Costmap2D::updateOrigin``); of the virtual obstacles, a handful of
stamped world cells, those still inside are kept. The occupancy is the real obstacles' layers,
painted in a configured order and combined by max: tracked objects inflated by the vehicle radius, a
safety margin and ``k`` sigma of their position uncertainty (moving ones over their whole sweep to
the predicted position, a neighbour's intent along its own sweep), point evidence younger than its
decay time inflated the same way, and the geofence. Virtual obstacles are the planner's own memory,
not obstacles: they are kept apart (:meth:`RollingGrid.virtual`), so the target, the route and the
governor's braking never see them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Collection, Iterable
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt
from pydantic import Field, model_validator

from companion.core.compiled import compiled
from companion.core.section import Section
from companion.core.types import Evidence, Geofence, Tracks

Layer = Literal["tracks", "points", "geofence"]
ALL_LAYERS: tuple[Layer, ...] = ("tracks", "points", "geofence")
BoolGrid = npt.NDArray[np.bool_]
StampGrid = npt.NDArray[np.float64]


FloatArray = npt.NDArray[np.float64]


class Footprints(NamedTuple):
    """Tracks as the grid paints them, row ``k`` for track ``k``: the arrays that painting and
    the governor's clearances share, read from the tracks once a tick."""

    position: FloatArray
    """(T, 2) north, east [m]"""
    half: FloatArray
    """(T, 2) half sizes (north, east); a circle's radius is its first [m]"""
    circle: npt.NDArray[np.bool_]
    sweep: FloatArray
    """(T, 2) from where it is to where it is painted to [m]"""
    intent: npt.NDArray[np.bool_]
    """the sweep is a neighbour's published intent (a prediction of a body, not a body)"""
    growth: FloatArray
    """(T,) how far beyond its footprint it is painted [m]"""

    def __len__(self) -> int:
        return len(self.growth)


NO_CELLS = np.empty((0, 2), dtype=np.int64)
NO_STAMPS = np.empty(0, dtype=np.float64)
MAX_WINDOW_CELLS = 1024
"""Cells per side of the window at most: 1 M cells, painted every tick (the default is 160)."""


class GridConfig(Section):
    """The window and how obstacles are painted on it."""

    size_m: float = Field(40.0, gt=0, le=500, description="side of the square window [m]")
    resolution_m: float = Field(0.25, gt=0, le=5, description="cell side [m]")
    safety_margin_m: float = Field(0.3, ge=0, le=10, description="clearance beyond the radius [m]")
    uncertainty_sigmas: float = Field(
        2.0, ge=0, le=10, description="track inflation per sigma of its position [-]"
    )
    prediction_horizon_s: float = Field(
        1.5, ge=0, le=10, description="moving tracks are painted this far ahead [s]"
    )
    point_decay_s: float = Field(
        30.0,
        gt=0,
        description="point evidence (static structure) is forgotten after [s]; shorter, and a "
        "maze's dead ends are forgotten and explored again",
    )
    virtual_decay_s: float = Field(
        20.0, gt=0, description="a virtual obstacle is forgotten after [s]"
    )
    layers: list[Layer] = Field(
        default_factory=lambda: list(ALL_LAYERS),
        description="painted in this order, combined by max",
    )

    @model_validator(mode="after")
    def _bounded(self) -> GridConfig:
        cells = self.size_m / self.resolution_m
        if cells > MAX_WINDOW_CELLS:
            raise ValueError(
                f"grid: size_m / resolution_m = {cells:.0f} cells a side, more than "
                f"{MAX_WINDOW_CELLS} (the control tick paints the whole window): "
                "make the window smaller or the cells coarser"
            )
        return self


def centre(cell: tuple[int, int], origin: tuple[int, int], r: float) -> tuple[float, float]:
    """``(north, east)`` of the centre of window cell ``(x, y)``, the window's world cell
    ``origin`` at ``[0, 0]``."""
    x, y = cell
    return ((origin[1] + y + 0.5) * r, (origin[0] + x + 0.5) * r)


class RollingGrid:
    """The window's origin and remembered layers; ``occupancy`` paints a fresh picture."""

    def __init__(
        self, config: GridConfig, vehicle_radius_m: float, geofence: Geofence | None = None
    ) -> None:
        self.config = config
        self.resolution = config.resolution_m
        """[m] a cell (read 20 times a tick: an attribute, not a property)."""
        self.radius = vehicle_radius_m
        self.geofence = geofence
        self.cells = max(3, round(config.size_m / config.resolution_m))
        self.origin = (0, 0)
        """World cell ``(i, j)`` of window cell ``[0, 0]``."""
        shape = (self.cells, self.cells)
        self.newest_point_s = -math.inf
        """The newest stamp of point evidence (an upper bound once it has left the window):
        none is in force once it is older than the decay, and none was ever remembered while
        it is -inf (most worlds have no walls, and the stamps were shifted and scanned whole
        every tick for nothing)."""
        self.point_stamps = np.full(shape, -math.inf)
        self._fence_memo: tuple[
            tuple[tuple[int, int], float], Geofence | None, tuple[int, int, int, int]
        ] = (((0, 0), math.nan), None, (0, 0, 0, 0))
        """:meth:`_fence_runs`' last window and margin, fence, and runs."""
        self.virtual_cells = NO_CELLS
        """World cells ``(i, j)`` of the remembered virtual obstacles, a row each, and when each
        was placed (:attr:`virtual_stamps`): a handful of cells (23 a tick on average in the
        shipped flights), kept and painted by kernels. A stamped picture of the window, shifted
        and compared whole, was 20 us a tick; a dict of the cells, looped over in Python, 23.
        A cell placed again has a row again: it is in force while its youngest row is."""
        self.virtual_stamps = NO_STAMPS
        inflate = self.inflation_m / config.resolution_m
        r = math.ceil(inflate)
        self._disc_rows = np.array(
            [
                (dy, math.isqrt(math.floor(inflate**2 - dy * dy)))
                for dy in range(-r, r + 1)
                if dy * dy <= inflate**2
            ],
            dtype=np.int64,
        )
        """The inflation disc ``x^2 + y^2 <= inflate^2`` as rows: offset and half-width."""

    # -- frames -------------------------------------------------------------------------------

    @property
    def inflation_m(self) -> float:
        """How far every obstacle is kept off: the vehicle's radius and the safety margin."""
        return self.radius + self.config.safety_margin_m

    def world_cell(self, north: float, east: float) -> tuple[int, int]:
        return (math.floor(east / self.resolution), math.floor(north / self.resolution))

    def to_cell(self, north: float, east: float) -> tuple[int, int]:
        """The window cell ``(x, y)`` of a point (may be outside the window)."""
        i, j = self.world_cell(north, east)
        return (i - self.origin[0], j - self.origin[1])

    def to_cells(
        self, points: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        """:meth:`to_cell` of every ``(north, east)`` row of ``points``: the columns ``x``, the
        rows ``y``, and which of them are inside the window."""
        x = np.floor(points[:, 1] / self.resolution).astype(np.int64) - self.origin[0]
        y = np.floor(points[:, 0] / self.resolution).astype(np.int64) - self.origin[1]
        return x, y, (x >= 0) & (x < self.cells) & (y >= 0) & (y < self.cells)

    def to_world(self, cell: tuple[int, int]) -> tuple[float, float]:
        """``(north, east)`` of a window cell's centre."""
        return centre(cell, self.origin, self.resolution)

    def centres(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """North of each row and east of each column of cell centres."""
        n = (self.origin[1] + np.arange(self.cells, dtype=np.float64) + 0.5) * self.resolution
        e = (self.origin[0] + np.arange(self.cells, dtype=np.float64) + 0.5) * self.resolution
        return np.asarray(n, dtype=np.float64), np.asarray(e, dtype=np.float64)

    @property
    def point_stamps(self) -> StampGrid:
        """When each cell last held point evidence (-inf: never)."""
        return self._point_stamps

    @point_stamps.setter
    def point_stamps(self, stamps: StampGrid) -> None:
        self._point_stamps = stamps
        self.newest_point_s = float(stamps.max(initial=-math.inf))

    def inside(self, cell: tuple[int, int]) -> bool:
        return 0 <= cell[0] < self.cells and 0 <= cell[1] < self.cells

    # -- rolling ------------------------------------------------------------------------------

    def recentre(self, north: float, east: float) -> tuple[int, int]:
        """Snap the window around a position; returns the shift in cells ``(dx, dy)``."""
        i, j = self.world_cell(north, east)
        new = (i - self.cells // 2, j - self.cells // 2)
        shift = (new[0] - self.origin[0], new[1] - self.origin[1])
        if shift != (0, 0):
            if self.newest_point_s > -math.inf:
                _shift(self._point_stamps, *shift)
            self.origin = new
            self._keep_virtual(0.0, math.inf)  # of any age, those still in the window
        return shift

    # -- memory ---------------------------------------------------------------------------------

    def remember_points(self, evidence: Iterable[Evidence]) -> None:
        for e in evidence:
            if not e.points_m:
                continue
            flat = itertools.chain.from_iterable(e.points_m)  # 2.5 x np.asarray's speed on pairs
            points = np.fromiter(flat, np.float64, 2 * len(e.points_m)).reshape(-1, 2)
            x, y, keep = self.to_cells(points)
            if keep.any():
                np.maximum.at(self._point_stamps, (y[keep], x[keep]), e.stamp_s)
                self.newest_point_s = max(self.newest_point_s, e.stamp_s)

    def remember_virtual(self, cells: Collection[tuple[int, int]], now: float) -> None:
        if not cells:  # most ticks: numpy's calls on nothing were 10 us
            return
        rows = np.array(list(cells), dtype=np.int64).reshape(-1, 2) + np.array(self.origin)
        self.virtual_cells = np.concatenate((self.virtual_cells, rows))
        self.virtual_stamps = np.concatenate((self.virtual_stamps, np.full(len(rows), now)))
        self._keep_virtual(now, self.config.virtual_decay_s)  # none outside the window

    def _keep_virtual(self, now: float, decay_s: float) -> None:
        """Forget for good the virtual obstacles outside the window or older than ``decay_s``."""
        ox, oy = self.origin
        kept = _kept(self.virtual_cells, self.virtual_stamps, ox, oy, self.cells, now, decay_s)
        self.virtual_cells, self.virtual_stamps = (
            self.virtual_cells[:kept],
            self.virtual_stamps[:kept],
        )

    def virtual(self, now: float) -> BoolGrid:
        """The remembered virtual obstacles still in force."""
        return self.with_virtual(np.zeros((self.cells, self.cells), dtype=np.bool_), now)

    def any_virtual(self, now: float) -> bool:
        """Whether a virtual obstacle is still in force."""
        self._keep_virtual(now, self.config.virtual_decay_s)
        return len(self.virtual_stamps) > 0

    def with_virtual(self, occupancy: BoolGrid, now: float) -> BoolGrid:
        """A copy of ``occupancy`` with the virtual obstacles in force set too."""
        self._keep_virtual(now, self.config.virtual_decay_s)
        blocked = occupancy.copy()
        _set_cells(blocked, self.virtual_cells, *self.origin)
        return blocked

    def forget_virtual(self) -> None:
        self.virtual_cells, self.virtual_stamps = NO_CELLS, NO_STAMPS

    def point_cells(self, now: float) -> npt.NDArray[np.int64]:
        """The rows and the columns, ``(2, N)`` in ``np.nonzero``'s order, of the cells of
        point evidence still in force (younger than its decay time)."""
        stamps = np.ascontiguousarray(self.point_stamps)
        return _in_force(stamps, now, self.config.point_decay_s)

    # -- painting -------------------------------------------------------------------------------

    def occupancy(self, tracks: Footprints, now: float) -> BoolGrid:
        """The real obstacles: every layer painted in order and combined by max (logical or)."""
        grid = np.zeros((self.cells, self.cells), dtype=np.bool_)
        c = self.config
        for layer in c.layers:
            if layer == "tracks":
                self._paint_tracks(grid, tracks)
            elif layer == "points" and now - self.newest_point_s <= c.point_decay_s:
                stamps = np.ascontiguousarray(self.point_stamps)
                _stamp_discs(grid, stamps, now, c.point_decay_s, self._disc_rows)
            elif layer == "geofence" and self.geofence is not None:
                self._paint_fence(grid, self.geofence)
        return grid

    def _paint_fence(self, grid: BoolGrid, fence: Geofence) -> None:
        """The rows whose centres lie beyond the fence's north edges less the radius and
        margin, and the columns beyond its east edges: a run at each end, set by slices, none
        where no cell lies beyond (:meth:`_fence_runs`)."""
        rows_below, rows_above, columns_below, columns_above = self._fence_runs(fence)
        if rows_below:
            grid[:rows_below] = True
        if rows_above < self.cells:
            grid[rows_above:] = True
        if columns_below:
            grid[:, :columns_below] = True
        if columns_above < self.cells:
            grid[:, columns_above:] = True

    def _fence_runs(self, fence: Geofence) -> tuple[int, int, int, int]:
        """The rows below and the first above the fence, the columns likewise (centres grow
        along each axis, found with the very sums :meth:`centres` makes), worked out again
        only when the window, the fence or the margin changed: the window moves at a cell
        crossing, and working them out and setting four slices, whether or not a cell lay
        beyond, every tick was a sixth of the occupancy's 47 us."""
        margin = self.inflation_m
        if self._fence_memo[0] != (self.origin, margin) or self._fence_memo[1] is not fence:
            ox, oy = self.origin
            rows = _beyond(
                oy, self.cells, self.resolution, fence.north_min + margin, fence.north_max - margin
            )
            columns = _beyond(
                ox, self.cells, self.resolution, fence.east_min + margin, fence.east_max - margin
            )
            self._fence_memo = ((self.origin, margin), fence, (*rows, *columns))
        return self._fence_memo[2]

    def footprints(self, tracks: Tracks) -> Footprints:
        """Each track's footprint, its sweep (a neighbour's own, its intent; else a mover's
        velocity over the prediction horizon; else none) and its growth: the radius, the
        margin and ``k`` sigma (its position covariance's largest eigenvalue)."""
        c = self.config
        sweep, growth = np.empty((len(tracks), 2)), np.empty(len(tracks))
        _sweeps_and_growth(
            np.ascontiguousarray(tracks.covariance),
            np.ascontiguousarray(tracks.velocity),
            np.ascontiguousarray(tracks.intent),
            np.ascontiguousarray(tracks.sweep),
            c.prediction_horizon_s,
            self.inflation_m,
            c.uncertainty_sigmas,
            sweep,
            growth,
        )
        return Footprints(
            tracks.position, tracks.size / 2, tracks.circle, sweep, tracks.intent, growth
        )

    def _paint_tracks(self, grid: BoolGrid, tracks: Footprints) -> None:
        """Every track's footprint, swept from now to the horizon when it moves, grown: the
        columns handed to the kernel as they are (a table of them was seven numpy calls)."""
        if not len(tracks):
            return
        ox, oy = self.origin
        _paint(
            grid,
            tracks.position,
            tracks.sweep,
            tracks.half,
            tracks.growth,
            tracks.circle,
            ox,
            oy,
            self.resolution,
        )


def _beyond(first: int, cells: int, r: float, low: float, high: float) -> tuple[int, int]:
    """Of the ``cells`` centres ``(first + k + 0.5) r`` (:meth:`RollingGrid.centres`), how many
    lie below ``low``, and the first that lies above ``high``."""
    below = _first_not(lambda k: (first + k + 0.5) * r < low, low / r - 0.5 - first, cells)
    above = _first_not(lambda k: (first + k + 0.5) * r <= high, high / r - 0.5 - first, cells)
    return below, above


def _first_not(holds: Callable[[int], bool], guess: float, cells: int) -> int:
    """The first ``k`` of ``0..cells`` where ``holds(k)`` does not (it holds up to some ``k``,
    then never again), stepped to from ``guess``, which rounding leaves a step or so away."""
    k = 0 if not guess > 0 else cells if guess > cells else math.ceil(guess)
    while k > 0 and not holds(k - 1):
        k -= 1
    while k < cells and holds(k):
        k += 1
    return k


@compiled("int64(int64[:, ::1], float64[::1], int64, int64, int64, float64, float64)")
def _kept(
    cells: npt.NDArray[np.int64],
    stamps: npt.NDArray[np.float64],
    ox: int,
    oy: int,
    side: int,
    now: float,
    decay_s: float,
) -> int:
    """How many rows of world ``cells`` (and their ``stamps``) lie in the window of ``side``
    cells at world cell ``(ox, oy)`` and are no older than ``decay_s`` (``now - stamp <=
    decay_s``); those rows are moved, in order, to the front of both."""
    kept = 0
    for k in range(cells.shape[0]):
        x, y = cells[k, 0] - ox, cells[k, 1] - oy
        if 0 <= x < side and 0 <= y < side and now - stamps[k] <= decay_s:
            cells[kept, 0], cells[kept, 1], stamps[kept] = cells[k, 0], cells[k, 1], stamps[k]
            kept += 1
    return kept


@compiled("void(boolean[:, ::1], int64[:, ::1], int64, int64)")
def _set_cells(grid: BoolGrid, cells: npt.NDArray[np.int64], ox: int, oy: int) -> None:
    """Set on ``grid`` the window cells of world ``cells`` (all inside: :func:`_kept`'s)."""
    for k in range(cells.shape[0]):
        grid[cells[k, 1] - oy, cells[k, 0] - ox] = True


@compiled("int64[:, ::1](float64[:, ::1], float64, float64)")
def _in_force(stamps: StampGrid, now: float, decay_s: float) -> npt.NDArray[np.int64]:
    """:meth:`RollingGrid.point_cells`: counted, then listed, with no picture of the window
    (numpy's comparison of the window, its picture and ``nonzero`` were a quarter of the ticks
    that need them, a vehicle inside an obstacle's margin)."""
    height, width = stamps.shape
    count = 0
    for y in range(height):
        for x in range(width):
            if now - stamps[y, x] <= decay_s:
                count += 1
    cells = np.empty((2, count), dtype=np.int64)
    k = 0
    for y in range(height):
        for x in range(width):
            if now - stamps[y, x] <= decay_s:
                cells[0, k], cells[1, k] = y, x
                k += 1
    return cells


@compiled("void(boolean[:, ::1], float64[:, ::1], float64, float64, int64[:, ::1])")
def _stamp_discs(
    grid: BoolGrid, stamps: StampGrid, now: float, decay_s: float, rows: npt.NDArray[np.int64]
) -> None:
    """Every cell of point evidence still in force (``now - stamp <= decay_s``, as
    :meth:`RollingGrid.points`) stamps the disc on ``grid``, given as ``rows`` of offset and
    half-width: the work is the set cells' discs, not the window (point evidence covers a few
    hundred cells of 25 600), and no picture of the points is made on the way. A run of such
    cells along a row stamps its discs' union, a span a disc row (a wall's cells, each disc
    stamped on its own, were 64 us a tick of a map flight; the runs are 32)."""
    height, width = stamps.shape
    for y in range(height):
        x = 0
        while x < width:
            if not now - stamps[y, x] <= decay_s:
                x += 1
                continue
            start = x
            while x < width and now - stamps[y, x] <= decay_s:
                x += 1
            for k in range(rows.shape[0]):  # the run is [start, x)
                row, half = y + rows[k, 0], rows[k, 1]
                if 0 <= row < height:
                    grid[row, max(start - half, 0) : min(x + half, width)] = True


@compiled(
    "void(float64[:, :, ::1], float64[:, ::1], boolean[::1], float64[:, ::1], float64, float64,"
    " float64, float64[:, ::1], float64[::1])"
)
def _sweeps_and_growth(
    covariance: FloatArray,
    velocity: FloatArray,
    intent: npt.NDArray[np.bool_],
    intent_sweep: FloatArray,
    horizon_s: float,
    grown_m: float,
    sigmas: float,
    sweep: FloatArray,
    growth: FloatArray,
) -> None:
    """:meth:`RollingGrid.footprints`' sweep and growth of each track, into ``sweep`` and
    ``growth``: sigma the root of the position covariance's largest eigenvalue, the growth
    ``grown_m + sigmas * sigma`` (a dozen numpy calls on a few rows were 34 us a tick; this
    is 14)."""
    for k in range(covariance.shape[0]):
        a, b, d = covariance[k, 0, 0], covariance[k, 0, 1], covariance[k, 1, 1]
        sigma = np.sqrt(max((a + d) / 2 + np.hypot((a - d) / 2, b), 0.0))
        growth[k] = grown_m + sigmas * sigma
        if intent[k]:
            sweep[k, 0], sweep[k, 1] = intent_sweep[k, 0], intent_sweep[k, 1]
        else:
            ahead = horizon_s if np.hypot(velocity[k, 0], velocity[k, 1]) > 0.1 else 0.0
            sweep[k, 0], sweep[k, 1] = velocity[k, 0] * ahead, velocity[k, 1] * ahead


@compiled(
    "void(boolean[:, ::1], float64[:, :], float64[:, :], float64[:, :], float64[:], boolean[:],"
    " int64, int64, float64)"
)
def _paint(
    grid: BoolGrid,
    position: FloatArray,
    sweep: FloatArray,
    half: FloatArray,
    growth: FloatArray,
    circle: npt.NDArray[np.bool_],
    ox: int,
    oy: int,
    r: float,
) -> None:
    """:meth:`RollingGrid._paint_tracks` cell by cell over each footprint's bounding box, the
    window's origin the world cell ``(ox, oy)``: a footprint's half sizes are grown by its
    growth. A cell is painted when its centre is within the footprint (a disc, or a box with
    corners rounded by the growth) of the sweep's nearest point."""
    cells = grid.shape[0]
    for k in range(position.shape[0]):
        pn, pe, tn, te, g = position[k, 0], position[k, 1], sweep[k, 0], sweep[k, 1], growth[k]
        hn, he = half[k, 0] + g, half[k, 1] + g
        if circle[k]:
            he = hn  # a disc's radius is its first half size, as the governor reads it
        y0 = int(np.floor((min(pn, pn + tn) - hn) / r)) - oy
        y1 = int(np.floor((max(pn, pn + tn) + hn) / r)) - oy
        x0 = int(np.floor((min(pe, pe + te) - he) / r)) - ox
        x1 = int(np.floor((max(pe, pe + te) + he) / r)) - ox
        length2 = tn * tn + te * te
        scale = length2 if length2 > 0 else 1.0
        for y in range(max(y0, 0), min(y1, cells - 1) + 1):
            n = (oy + y + 0.5) * r - pn
            for x in range(max(x0, 0), min(x1, cells - 1) + 1):
                e = (ox + x + 0.5) * r - pe
                t = min(max((n * tn + e * te) / scale, 0.0), 1.0)
                on, oe = n - t * tn, e - t * te  # offset from the sweep's nearest point
                if circle[k]:
                    inside = on**2 + oe**2 <= hn**2
                else:
                    qn = max(abs(on) - (hn - g), 0.0)
                    qe = max(abs(oe) - (he - g), 0.0)
                    inside = qn**2 + qe**2 <= g**2 + 1e-12
                if inside:
                    grid[y, x] = True


@compiled("void(float64[:, :], int64, int64)")
def _shift(layer: StampGrid, dx: int, dy: int) -> None:
    """``layer`` seen from an origin moved by ``(dx, dy)`` cells, in place: each cell takes the
    value of the cell ``(dx, dy)`` beyond it, -inf where that lies outside. Rows and cells are
    visited away from the shift, so each value is read before it is overwritten (a new layer,
    filled and copied into, was 67 us of each cell crossing in a map's flight)."""
    height, width = layer.shape
    for i in range(height):
        y = i if dy >= 0 else height - 1 - i
        sy = y + dy
        for j in range(width):
            x = j if dx >= 0 else width - 1 - j
            sx = x + dx
            layer[y, x] = layer[sy, sx] if 0 <= sy < height and 0 <= sx < width else -np.inf
