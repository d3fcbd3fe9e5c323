"""The rolling local grid: a vehicle-centred window anchored to world cells.

World cell ``(i, j)`` covers east ``[i, i+1) r`` and north ``[j, j+1) r`` (``r`` the resolution);
in the window, array index ``[y, x]`` is world cell ``(origin_x + x, origin_y + y)``, so the
planner's ``x`` is east and ``y`` is north. When the vehicle crosses a cell the origin snaps by
whole cells and the remembered layers (point evidence, virtual obstacles, both stamped) are
shifted with numpy slices, keeping the overlap and clearing what entered (Nav2's
``Costmap2D::updateOrigin``). The occupancy is the real obstacles' layers, painted in a
configured order and combined by max: tracked objects inflated by the vehicle radius, a safety
margin and ``k`` sigma of their position uncertainty (moving ones over their whole sweep to the
predicted position, a neighbour's intent along its own sweep), point evidence younger than its
decay time inflated the same way, and the geofence. Virtual obstacles are the planner's own
memory, not obstacles: they are kept apart (:meth:`RollingGrid.virtual`), so the target, the
route and the governor's braking never see them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Literal

import numpy as np
import numpy.typing as npt
from pydantic import Field, model_validator

from companion.core.section import Section
from companion.core.types import Evidence, Geofence, TrackEstimate

Layer = Literal["tracks", "points", "geofence"]
ALL_LAYERS: tuple[Layer, ...] = ("tracks", "points", "geofence")
BoolGrid = npt.NDArray[np.bool_]
StampGrid = npt.NDArray[np.float64]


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


class RollingGrid:
    """The window's origin and remembered layers; ``occupancy`` paints a fresh picture."""

    def __init__(
        self, config: GridConfig, vehicle_radius_m: float, geofence: Geofence | None = None
    ) -> None:
        self.config = config
        self.radius = vehicle_radius_m
        self.geofence = geofence
        self.cells = max(3, round(config.size_m / config.resolution_m))
        self.origin = (0, 0)
        """World cell ``(i, j)`` of window cell ``[0, 0]``."""
        shape = (self.cells, self.cells)
        self.point_stamps: StampGrid = np.full(shape, -math.inf)
        self.virtual_stamps: StampGrid = np.full(shape, -math.inf)
        inflate = (vehicle_radius_m + config.safety_margin_m) / config.resolution_m
        r = math.ceil(inflate)
        self._disc_rows = [
            (dy, math.isqrt(math.floor(inflate**2 - dy * dy)))
            for dy in range(-r, r + 1)
            if dy * dy <= inflate**2
        ]
        """The inflation disc ``x^2 + y^2 <= inflate^2`` as rows: offset and half-width."""

    # -- frames -------------------------------------------------------------------------------

    @property
    def resolution(self) -> float:
        return self.config.resolution_m

    def world_cell(self, north: float, east: float) -> tuple[int, int]:
        return (math.floor(east / self.resolution), math.floor(north / self.resolution))

    def to_cell(self, north: float, east: float) -> tuple[int, int]:
        """The window cell ``(x, y)`` of a point (may be outside the window)."""
        i, j = self.world_cell(north, east)
        return (i - self.origin[0], j - self.origin[1])

    def to_world(self, cell: tuple[int, int]) -> tuple[float, float]:
        """``(north, east)`` of a window cell's centre."""
        x, y = cell
        return (
            (self.origin[1] + y + 0.5) * self.resolution,
            (self.origin[0] + x + 0.5) * self.resolution,
        )

    def centres(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """North of each row and east of each column of cell centres."""
        n = (self.origin[1] + np.arange(self.cells, dtype=np.float64) + 0.5) * self.resolution
        e = (self.origin[0] + np.arange(self.cells, dtype=np.float64) + 0.5) * self.resolution
        return np.asarray(n, dtype=np.float64), np.asarray(e, dtype=np.float64)

    def inside(self, cell: tuple[int, int]) -> bool:
        return 0 <= cell[0] < self.cells and 0 <= cell[1] < self.cells

    # -- rolling ------------------------------------------------------------------------------

    def recentre(self, north: float, east: float) -> tuple[int, int]:
        """Snap the window around a position; returns the shift in cells ``(dx, dy)``."""
        i, j = self.world_cell(north, east)
        new = (i - self.cells // 2, j - self.cells // 2)
        shift = (new[0] - self.origin[0], new[1] - self.origin[1])
        if shift != (0, 0):
            self.point_stamps = _shifted(self.point_stamps, shift)
            self.virtual_stamps = _shifted(self.virtual_stamps, shift)
            self.origin = new
        return shift

    # -- memory ---------------------------------------------------------------------------------

    def remember_points(self, evidence: Iterable[Evidence]) -> None:
        for e in evidence:
            if not e.points_m:
                continue
            pts = np.asarray(e.points_m, dtype=np.float64)
            x = np.floor(pts[:, 1] / self.resolution).astype(np.int64) - self.origin[0]
            y = np.floor(pts[:, 0] / self.resolution).astype(np.int64) - self.origin[1]
            keep = (x >= 0) & (x < self.cells) & (y >= 0) & (y < self.cells)
            np.maximum.at(self.point_stamps, (y[keep], x[keep]), e.stamp_s)

    def remember_virtual(self, cells: Iterable[tuple[int, int]], now: float) -> None:
        for x, y in cells:
            if 0 <= x < self.cells and 0 <= y < self.cells:
                self.virtual_stamps[y, x] = now

    def virtual(self, now: float) -> BoolGrid:
        """The remembered virtual obstacles still in force."""
        return np.asarray(now - self.virtual_stamps <= self.config.virtual_decay_s)

    def points(self, now: float) -> BoolGrid:
        """The cells of point evidence still in force (younger than its decay time)."""
        return np.asarray(now - self.point_stamps <= self.config.point_decay_s)

    def forget_virtual(self) -> None:
        self.virtual_stamps[:] = -math.inf

    # -- painting -------------------------------------------------------------------------------

    def occupancy(self, tracks: Sequence[TrackEstimate], now: float) -> BoolGrid:
        """The real obstacles: every layer painted in order and combined by max (logical or)."""
        grid = np.zeros((self.cells, self.cells), dtype=np.bool_)
        c = self.config
        for layer in c.layers:
            if layer == "tracks":
                self._paint_tracks(grid, tracks)
            elif layer == "points":
                grid |= self._inflated(self.points(now))
            elif layer == "geofence" and self.geofence is not None:
                n, e = self.centres()
                fence = self.geofence
                margin = self.radius + c.safety_margin_m
                outside_n = (n < fence.north_min + margin) | (n > fence.north_max - margin)
                outside_e = (e < fence.east_min + margin) | (e > fence.east_max - margin)
                grid |= outside_n[:, None] | outside_e[None, :]
        return grid

    def _paint_tracks(self, grid: BoolGrid, tracks: Sequence[TrackEstimate]) -> None:
        """Every track's footprint, swept from now to the horizon when it moves, grown by the
        radius, the margin and ``k`` sigma (its covariance's largest eigenvalue). One numpy pass
        per size class (boxes padded to the next power of two), not one per track."""
        if not tracks:
            return
        r = self.resolution
        grow = self.growth(tracks)
        size = np.array([t.size_m for t in tracks], dtype=np.float64)
        half_n, half_e = size[:, 0] / 2 + grow, size[:, 1] / 2 + grow
        pn, pe = np.array([t.position_m for t in tracks], dtype=np.float64).T
        dn, de = self.sweeps(tracks).T
        y0 = np.floor((np.minimum(pn, pn + dn) - half_n) / r).astype(np.int64) - self.origin[1]
        y1 = np.floor((np.maximum(pn, pn + dn) + half_n) / r).astype(np.int64) - self.origin[1]
        x0 = np.floor((np.minimum(pe, pe + de) - half_e) / r).astype(np.int64) - self.origin[0]
        x1 = np.floor((np.maximum(pe, pe + de) + half_e) / r).astype(np.int64) - self.origin[0]
        seen = (y1 >= 0) & (y0 < self.cells) & (x1 >= 0) & (x0 < self.cells)
        side = np.minimum(np.maximum(y1 - y0, x1 - x0) + 1, self.cells)
        size_class = np.ceil(np.log2(np.maximum(side, 8))).astype(np.int64)
        circle = np.array([t.shape == "circle" for t in tracks])
        for k in np.unique(size_class[seen]):
            i = np.nonzero(seen & (size_class == k))[0]
            span = np.arange(min(2**k, self.cells))  # a box wider than the window: its cells
            ys = np.clip(y0[i, None], 0, None) + span  # (T, S): rows of each track's box
            xs = np.clip(x0[i, None], 0, None) + span
            n = ((self.origin[1] + ys + 0.5) * r - pn[i, None])[:, :, None]
            e = ((self.origin[0] + xs + 0.5) * r - pe[i, None])[:, None, :]
            tn, te = dn[i, None, None], de[i, None, None]
            length2 = tn * tn + te * te
            t = np.clip((n * tn + e * te) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
            on, oe = n - t * tn, e - t * te  # offset from the nearest point of the sweep
            hn, he, g = half_n[i, None, None], half_e[i, None, None], grow[i, None, None]
            round_ = on**2 + oe**2 <= hn**2
            qn = np.maximum(np.abs(on) - (hn - g), 0.0)
            qe = np.maximum(np.abs(oe) - (he - g), 0.0)
            boxed = qn**2 + qe**2 <= g**2 + 1e-12  # a box grown by ``grow``, corners rounded
            inside = np.where(circle[i, None, None], round_, boxed)
            inside &= (ys < self.cells)[:, :, None] & (xs < self.cells)[:, None, :]
            tt, yy, xx = np.nonzero(inside)
            grid[ys[tt, yy], xs[tt, xx]] = True

    def growth(self, tracks: Sequence[TrackEstimate]) -> npt.NDArray[np.float64]:
        """How far beyond its footprint each track is painted: the radius, the margin and
        ``k`` sigma (its position covariance's largest eigenvalue) [m]."""
        cov = np.array([t.covariance[:2, :2] for t in tracks], dtype=np.float64).reshape(-1, 2, 2)
        a, b, d = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
        sigma = np.sqrt(np.maximum((a + d) / 2 + np.hypot((a - d) / 2, b), 0.0))
        grow = self.radius + self.config.safety_margin_m + self.config.uncertainty_sigmas * sigma
        return np.asarray(grow, dtype=np.float64)

    def sweeps(self, tracks: Sequence[TrackEstimate]) -> npt.NDArray[np.float64]:
        """Each track's sweep (north, east) from where it is to where it is painted to [m]: a
        neighbour's own (its intent), else a mover's velocity over the prediction horizon,
        else none."""
        v = np.array([t.velocity_mps for t in tracks], dtype=np.float64).reshape(-1, 2)
        moving = np.hypot(v[:, 0], v[:, 1]) > 0.1
        sweep = v * np.where(moving, self.config.prediction_horizon_s, 0.0)[:, None]
        for k, t in enumerate(tracks):
            if t.sweep_m is not None:
                sweep[k] = t.sweep_m
        return sweep

    def _inflated(self, cells: BoolGrid) -> BoolGrid:
        """``cells`` dilated by the disc of radius + margin: the disc's rows are runs of cells,
        so it is the union over its rows of a run-length dilation along x (prefix sums) shifted
        by the row's offset; four times faster than ``ndimage.binary_dilation`` at 160^2."""
        size = self.cells
        sums = np.zeros((size, size + 1), dtype=np.int32)
        np.cumsum(cells, axis=1, out=sums[:, 1:])
        x = np.arange(size)
        out = np.zeros_like(cells)
        runs: dict[int, BoolGrid] = {}
        for dy, w in self._disc_rows:
            if w not in runs:
                lo, hi = np.clip(x - w, 0, size), np.clip(x + w + 1, 0, size)
                runs[w] = sums[:, hi] - sums[:, lo] > 0
            if dy >= 0:
                out[dy:] |= runs[w][: size - dy]
            else:
                out[:dy] |= runs[w][-dy:]
        return out


def _shifted(layer: StampGrid, shift: tuple[int, int]) -> StampGrid:
    """``layer`` seen from an origin moved by ``shift`` cells: the overlap kept, the rest empty."""
    dx, dy = shift
    size = layer.shape[0]
    out = np.full_like(layer, -math.inf)
    if abs(dx) >= size or abs(dy) >= size:
        return out
    src_y = slice(max(dy, 0), size + min(dy, 0))
    dst_y = slice(max(-dy, 0), size + min(-dy, 0))
    src_x = slice(max(dx, 0), size + min(dx, 0))
    dst_x = slice(max(-dx, 0), size + min(-dx, 0))
    out[dst_y, dst_x] = layer[src_y, src_x]
    return out
