"""The true world: obstacles in the horizontal plane, exact signed distances, collisions.

Coordinates are ``[north, east]`` metres. Every shape answers ``distance(points, t)``: the signed
Euclidean distance from each point (an ``(..., 2)`` array) to its surface at time ``t``
(negative inside), so one formula serves one position and a whole grid of them. The vehicle
(a disc of radius ``r``) collides when the distance from its centre is below ``r``; its clearance
is that distance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from companion.core.compiled import compiled
from companion.core.footprint import footprint_distance
from companion.core.polygon import ConvexPolygon

Vector2 = tuple[float, float]
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
SURFACE_SPACING_M = 0.25
"""Spacing of the simulated surface returns along a wall [m]."""
RANGE_SLACK_M = 1e-6
"""How much farther squared distances look than a range: they and ``hypot`` may differ in the
last bits, and ``hypot`` decides."""
SURFACE_M = 0.02
"""A traced ray whose tip is this near a surface has hit it."""
TRACE_STEPS = 64


def moved(center: Vector2, velocity: Vector2, t: float) -> Vector2:
    """Where a shape moving at constant ``velocity`` from ``center`` is at time ``t``."""
    return (center[0] + velocity[0] * t, center[1] + velocity[1] * t)


@dataclass(frozen=True)
class Box:
    """Axis-aligned rectangle: ``center`` and ``size`` along north and east."""

    center: Vector2
    size: Vector2
    velocity: Vector2 = (0.0, 0.0)

    def center_at(self, t: float) -> Vector2:
        return moved(self.center, self.velocity, t)

    def bounds(self) -> tuple[Vector2, Vector2]:
        """The lowest and highest ``[north, east]`` it covers at time 0."""
        (n, e), (sn, se) = self.center, self.size
        return (n - sn / 2, e - se / 2), (n + sn / 2, e + se / 2)

    def distance(self, at: npt.ArrayLike, t: float) -> FloatArray:
        p = np.asarray(at, dtype=np.float64)
        q = np.abs(p - self.center_at(t)) - np.multiply(self.size, 0.5)
        outside = np.hypot(np.maximum(q[..., 0], 0.0), np.maximum(q[..., 1], 0.0))
        return np.asarray(outside + np.minimum(q.max(axis=-1), 0.0), dtype=np.float64)


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder (a disc in plan), possibly moving at constant velocity."""

    center: Vector2
    radius: float
    velocity: Vector2 = (0.0, 0.0)

    def center_at(self, t: float) -> Vector2:
        return moved(self.center, self.velocity, t)

    def bounds(self) -> tuple[Vector2, Vector2]:
        (n, e), r = self.center, self.radius
        return (n - r, e - r), (n + r, e + r)

    def distance(self, at: npt.ArrayLike, t: float) -> FloatArray:
        p = np.asarray(at, dtype=np.float64)
        d = p - self.center_at(t)
        return np.asarray(np.hypot(d[..., 0], d[..., 1]) - self.radius, dtype=np.float64)


@dataclass(frozen=True)
class Polygon:
    """A convex polygon, vertices ``[north, east]``."""

    shape: ConvexPolygon

    @property
    def vertices(self) -> npt.NDArray[np.float64]:
        return self.shape.vertices

    def center_at(self, t: float) -> Vector2:
        n, e = self.shape.vertices.mean(axis=0)
        return (float(n), float(e))

    def bounds(self) -> tuple[Vector2, Vector2]:
        (ln, le), (hn, he) = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return (float(ln), float(le)), (float(hn), float(he))

    def distance(self, at: npt.ArrayLike, t: float | FloatArray) -> FloatArray:
        """``t`` does not matter: a polygon does not move."""
        p = np.asarray(at, dtype=np.float64)
        inside = self.shape.face_functions(p[..., 0], p[..., 1]).max(axis=0)
        a = self.shape.vertices
        ab = np.roll(a, -1, axis=0) - a
        p = p[..., None, :]  # against every edge
        s = np.clip(((p - a) * ab).sum(axis=-1) / (ab * ab).sum(axis=-1), 0.0, 1.0)
        gap = p - (a + s[..., None] * ab)
        outside = np.hypot(gap[..., 0], gap[..., 1]).min(axis=-1)
        return np.asarray(np.where(inside <= 0.0, inside, outside), dtype=np.float64)


@dataclass(frozen=True, eq=False)
class CellMap:
    """Blocked square cells: cell ``(x, y)`` covers north ``[y, y+1) r``, east ``[x, x+1) r``."""

    blocked: npt.NDArray[np.bool_]
    resolution: float
    _surface: npt.NDArray[np.bool_] = field(init=False, repr=False)
    _centres: npt.NDArray[np.float64] = field(init=False, repr=False)
    _faces: npt.NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        padded = np.pad(self.blocked, 1, constant_values=False)
        inner = padded[1:-1, 1:-1]
        surface = inner & ~(
            padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
        )
        ys, xs = np.nonzero(surface)
        object.__setattr__(self, "_surface", np.ascontiguousarray(surface))
        object.__setattr__(self, "_centres", (np.column_stack((ys, xs)) + 0.5) * self.resolution)
        faces = []
        # Returns every SURFACE_SPACING_M along each face that looks onto a free cell, corners
        # included, as a scanning range sensor sees a wall.
        count = max(2, math.ceil(self.resolution / SURFACE_SPACING_M) + 1)
        for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            open_side = (
                inner
                & ~padded[1 + dy : padded.shape[0] - 1 + dy, 1 + dx : padded.shape[1] - 1 + dx]
            )
            fy, fx = np.nonzero(open_side)
            for along in np.linspace(0.0, 1.0, count):
                north = fy + 0.5 + 0.5 * dy + (along - 0.5) * (dx != 0)
                east = fx + 0.5 + 0.5 * dx + (along - 0.5) * (dy != 0)
                faces.append(np.column_stack((north, east)) * self.resolution)
        object.__setattr__(self, "_faces", np.vstack(faces) if faces else np.zeros((0, 2)))

    @property
    def surface_points(self) -> npt.NDArray[np.float64]:
        """Points ``[north, east]`` on the faces of blocked cells that face free space: where a
        range sensor's returns lie."""
        return self._faces

    def surface_points_within(self, at: tuple[float, float], range_m: float) -> FloatArray:
        """The :attr:`surface_points` no farther than ``range_m`` from ``at`` (by ``hypot``), in
        their order (:func:`_within`)."""
        return self._faces[_within(self._faces, at[0], at[1], range_m)]

    def occupied(self, at: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        cells = np.floor(np.asarray(at, dtype=np.float64) / self.resolution).astype(np.int64)
        h, w = self.blocked.shape
        y, x = cells[..., 0], cells[..., 1]
        inside = (y >= 0) & (y < h) & (x >= 0) & (x < w)
        out = np.zeros(cells.shape[:-1], dtype=np.bool_)
        out[inside] = self.blocked[y[inside], x[inside]]
        return out

    def distance(self, at: npt.ArrayLike, t: float | FloatArray = 0.0) -> FloatArray:
        """Exact distance to the nearest blocked cell's edge (negative inside one), as
        :func:`_signed_distances` finds it. ``t`` does not matter: the map does not move."""
        p = np.asarray(at, dtype=np.float64)
        flat = np.ascontiguousarray(p.reshape(-1, 2))
        blocked = np.ascontiguousarray(self.blocked)
        signed = _signed_distances(blocked, self._surface, self.resolution, flat)
        return signed.reshape(p.shape[:-1])

    def nearer_than(self, north: FloatArray, east: FloatArray, radius: float) -> BoolArray:
        """``distance < radius`` on the grid of points ``north`` x ``east`` (each ascending):
        inside a blocked cell, or nearer than ``radius`` to an edge of a surface cell, each
        surface cell measured, as :func:`_signed_distances` measures, only at the points of its
        square grown by ``radius`` (the nearest-cell search from every point of a room map's
        grid took 300 ms)."""
        out = self.occupied(np.stack(np.meshgrid(north, east, indexing="ij"), -1))
        half = self.resolution / 2
        c = self._centres
        if not len(c):
            return out
        i, valid_i = _windows(north, c[:, 0] - half - radius, c[:, 0] + half + radius)
        j, valid_j = _windows(east, c[:, 1] - half - radius, c[:, 1] + half + radius)
        qn = np.maximum(np.abs(c[:, 0, None] - north[i]) - half, 0.0)
        qe = np.maximum(np.abs(c[:, 1, None] - east[j]) - half, 0.0)
        chunk = max(1, CHUNK_DISTANCES // (i.shape[1] * j.shape[1]))
        for k in range(0, len(c), chunk):
            part = slice(k, k + chunk)
            near = np.hypot(qn[part, :, None], qe[part, None, :]) < radius
            near &= valid_i[part, :, None] & valid_j[part, None, :]
            cell, a, b = np.nonzero(near)
            out[i[part][cell, a], j[part][cell, b]] = True
        return out


@compiled("int64[::1](float64[:, ::1], float64, float64, float64)")
def _within(points: FloatArray, north: float, east: float, range_m: float) -> npt.NDArray[np.int64]:
    """The indices of ``points`` no farther than ``range_m`` from ``(north, east)`` by
    ``hypot``, in order; a squared distance within a hair more (``RANGE_SLACK_M``) first, as
    cheaper: in one pass (numpy's passes over a room map's 7000 points and their temporaries
    were 53 us a scan; this is 23)."""
    reach2 = (range_m + RANGE_SLACK_M) ** 2
    out = np.empty(points.shape[0], dtype=np.int64)
    count = 0
    for i in range(points.shape[0]):
        dn, de = points[i, 0] - north, points[i, 1] - east
        if dn * dn + de * de <= reach2 and math.hypot(dn, de) <= range_m:
            out[count] = i
            count += 1
    return out[:count]


@compiled(
    "void(float64[:, ::1], float64[::1], int64[::1], float64[:, ::1], float64[:, ::1], "
    "float64[::1], int64[::1], float64[:, ::1], float64[:, ::1], float64[:, ::1], "
    "float64[:, ::1])"
)
def _discs_and_boxes(
    points: FloatArray,
    times: FloatArray,
    discs: npt.NDArray[np.int64],
    disc_centre: FloatArray,
    disc_velocity: FloatArray,
    radius: FloatArray,
    boxes: npt.NDArray[np.int64],
    box_centre: FloatArray,
    box_velocity: FloatArray,
    half: FloatArray,
    out: FloatArray,
) -> None:
    """``out[i, k]``: the signed distance from point ``i`` at ``times[i]`` to the disc or box
    whose shape index is ``k``, as :meth:`Cylinder.distance` and :meth:`Box.distance` give it,
    float for float: a centre moves to ``c + v t``. Where numpy's passes over every pair and
    their temporaries were the cost: the forest's 45 trees, the judge's 50 steps 72 -> 36 us
    (the clearances); the U-trap's scan 16 -> 8 us."""
    for i in range(points.shape[0]):
        north, east, t = points[i, 0], points[i, 1], times[i]
        for j in range(discs.shape[0]):
            cn = disc_centre[j, 0] + disc_velocity[j, 0] * t
            ce = disc_centre[j, 1] + disc_velocity[j, 1] * t
            r = radius[j]
            out[i, discs[j]] = footprint_distance(north, east, cn, ce, 0.0, 0.0, r, r, True)
        for j in range(boxes.shape[0]):
            cn = box_centre[j, 0] + box_velocity[j, 0] * t
            ce = box_centre[j, 1] + box_velocity[j, 1] * t
            hn, he = half[j, 0], half[j, 1]
            out[i, boxes[j]] = footprint_distance(north, east, cn, ce, 0.0, 0.0, hn, he, False)


@compiled("float64[::1](boolean[:, ::1], boolean[:, ::1], float64, float64[:, ::1])")
def _signed_distances(
    blocked: BoolArray, surface: BoolArray, resolution: float, points: FloatArray
) -> FloatArray:
    """From each of ``points`` to the nearest edge of a blocked cell: inside one, minus the
    depth to its nearest side; outside, the nearest edge of a ``surface`` cell (inf with
    none), as :meth:`CellMap.nearer_than` measures an edge, found in square rings of cells
    about the point's cell, ring by ring, until a ring can hold none nearer (a cell ``r`` rings
    out is more than ``r - 1`` cells away; one ring more is looked at, so that rounding cannot
    hide a nearer one). NaN for a point that is not finite. The judge's truth on a room map, 50
    steps at once, took 174 us as a k-d tree's nearest cells and numpy's passes; this takes
    7."""
    height, width = blocked.shape
    half = resolution / 2
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        north, east = points[i, 0], points[i, 1]
        if not (math.isfinite(north) and math.isfinite(east)):
            out[i] = math.nan
            continue
        cy, cx = math.floor(north / resolution), math.floor(east / resolution)
        if 0 <= cy < height and 0 <= cx < width and blocked[cy, cx]:
            depth = max(abs(np.mod(north, resolution) - half), abs(np.mod(east, resolution) - half))
            out[i] = depth - half
            continue
        last = max(abs(cy), abs(height - 1 - cy), abs(cx), abs(width - 1 - cx))
        best = math.inf
        for ring in range(last + 1):
            if (ring - 2) * resolution >= best:
                break
            for y in range(max(cy - ring, 0), min(cy + ring, height - 1) + 1):
                step = 1 if abs(y - cy) == ring else 2 * ring  # a whole row, or its two ends
                for x in range(cx - ring, cx + ring + 1, step):
                    if 0 <= x < width and surface[y, x]:
                        dn = max(abs((y + 0.5) * resolution - north) - half, 0.0)
                        de = max(abs((x + 0.5) * resolution - east) - half, 0.0)
                        best = min(best, math.hypot(dn, de))
        out[i] = best
    return out


CHUNK_DISTANCES = 4_000_000
"""Point-to-cell distances worked out at once."""


Kind = TypeVar("Kind", Box, Cylinder)


def _columns(
    shapes: Sequence[Shape], kind: type[Kind]
) -> tuple[npt.NDArray[np.intp], FloatArray, FloatArray, list[Kind]]:
    """The shapes of ``kind``: their indices among ``shapes``, their centres and velocities (a
    row each), and the shapes."""
    kept = [(i, s) for i, s in enumerate(shapes) if isinstance(s, kind)]
    centre = np.array([s.center for _, s in kept], dtype=np.float64).reshape(-1, 2)
    velocity = np.array([s.velocity for _, s in kept], dtype=np.float64).reshape(-1, 2)
    return np.array([i for i, _ in kept], dtype=np.intp), centre, velocity, [s for _, s in kept]


def _spans(
    values: FloatArray, low: FloatArray, high: FloatArray
) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Where the ascending ``values`` within each ``[low, high]`` start and stop (a slice's
    ends), one more on each side: a value rounded across a bound is measured, never skipped."""
    start = np.maximum(np.searchsorted(values, low) - 1, 0)
    return start, np.minimum(np.searchsorted(values, high, side="right") + 1, len(values))


def _windows(
    values: FloatArray, low: FloatArray, high: FloatArray
) -> tuple[npt.NDArray[np.intp], BoolArray]:
    """:func:`_spans` as rows of indices of one width (clipped to ``values``), and which of
    them are in their span."""
    start, stop = _spans(values, low, high)
    width = max(int((stop - start).max()), 1)
    index = start[:, None] + np.arange(width)
    return np.minimum(index, len(values) - 1), index < stop[:, None]


Shape = Box | Cylinder | Polygon


@dataclass(frozen=True)
class World:
    """Every obstacle of a scenario."""

    shapes: Sequence[Shape] = ()
    cells: CellMap | None = None

    def clearances(self, at: npt.ArrayLike, t: float | FloatArray) -> FloatArray:
        """Signed distance from each of ``p`` to the nearest obstacle surface at ``t`` (one
        time, or each point's own)."""
        p = np.asarray(at, dtype=np.float64)
        nearest = np.full(p.shape[:-1], math.inf)
        if self.shapes:
            nearest = self.shape_distances(p, t).min(axis=-1)
        if self.cells is not None:
            nearest = np.minimum(nearest, self.cells.distance(p, t))
        return nearest

    def nearer_than(self, north: FloatArray, east: FloatArray, radius: float) -> BoolArray:
        """``clearances < radius`` at time 0 on the grid of points ``north`` x ``east`` (each
        ascending): each shape measured by its own distance, only at the points of its bounds
        grown by ``radius`` (a forest's whole grid against every tree took 128 ms)."""
        out = np.zeros((len(north), len(east)), dtype=np.bool_)
        bounds = np.array([shape.bounds() for shape in self.shapes]).reshape(-1, 2, 2)
        n0, n1 = _spans(north, bounds[:, 0, 0] - radius, bounds[:, 1, 0] + radius)
        e0, e1 = _spans(east, bounds[:, 0, 1] - radius, bounds[:, 1, 1] + radius)
        for shape, rows, cols in zip(
            self.shapes, map(slice, n0, n1), map(slice, e0, e1), strict=True
        ):
            points = np.stack(np.meshgrid(north[rows], east[cols], indexing="ij"), -1)
            out[rows, cols] |= shape.distance(points, 0.0) < radius
        if self.cells is not None:
            out |= self.cells.nearer_than(north, east, radius)
        return out

    def shape_distances(self, at: npt.ArrayLike, t: float | FloatArray) -> FloatArray:
        """Signed distance from each of ``p`` to each shape at ``t`` (one time, or each point's
        own: a flight's truth, 50 steps at once): ``(..., shapes)``; the cylinders and the boxes
        in one kernel (:func:`_discs_and_boxes`), each polygon in one numpy pass."""
        p = np.asarray(at, dtype=np.float64)
        flat = np.ascontiguousarray(p.reshape(-1, 2))
        times = np.array(np.broadcast_to(np.asarray(t, dtype=np.float64), p.shape[:-1])).ravel()
        out = np.empty((len(flat), len(self.shapes)))
        _discs_and_boxes(flat, times, *self._cylinders, *self._boxes, out)
        for i, polygon in self._polygons:
            out[:, i] = polygon.distance(flat, times)
        return out.reshape((*p.shape[:-1], len(self.shapes)))

    @cached_property
    def _cylinders(self) -> tuple[npt.NDArray[np.intp], FloatArray, FloatArray, FloatArray]:
        """Their indices among the shapes, centres, velocities and radii."""
        k, centre, velocity, kept = _columns(self.shapes, Cylinder)
        return k, centre, velocity, np.array([s.radius for s in kept], dtype=np.float64)

    @cached_property
    def _boxes(self) -> tuple[npt.NDArray[np.intp], FloatArray, FloatArray, FloatArray]:
        """Their indices among the shapes, centres, velocities and half sizes."""
        k, centre, velocity, kept = _columns(self.shapes, Box)
        half = np.array([s.size for s in kept], dtype=np.float64).reshape(-1, 2) / 2
        return k, centre, velocity, half

    @cached_property
    def _polygons(self) -> list[tuple[int, Polygon]]:
        """Their indices among the shapes, and the polygons (each measured on its own)."""
        return [(i, s) for i, s in enumerate(self.shapes) if isinstance(s, Polygon)]

    def ranges(self, origin: Vector2, headings: FloatArray, range_m: float, t: float) -> FloatArray:
        """How far each ray from ``origin`` along ``headings`` (NED angles) travels before it
        touches a surface (inf: nothing within ``range_m``), by sphere tracing: each ray
        advances by the clearance at its tip, so what is behind a surface stays unseen."""
        direction = np.column_stack((np.cos(headings), np.sin(headings)))
        r = np.zeros(len(direction))
        live = np.ones(len(direction), dtype=bool)
        for _ in range(TRACE_STEPS):
            if not live.any():
                break
            tips = np.asarray(origin) + direction[live] * r[live, None]
            clearance = self.clearances(tips, t)
            step = np.maximum(clearance, SURFACE_M)
            hit = clearance < SURFACE_M
            idx = np.flatnonzero(live)
            r[idx[~hit]] += step[~hit]
            live[idx[hit]] = False
            live &= r <= range_m
        ranges = np.where(r <= range_m, r, np.inf)
        ranges[live] = np.inf  # still travelling after TRACE_STEPS: open space
        return ranges

    def clearance(self, point: Vector2, t: float) -> float:
        """Signed distance from ``point`` to the nearest obstacle surface at time ``t``."""
        return float(self.clearances(point, t))

    def collides(self, point: Vector2, radius: float, t: float) -> bool:
        return self.clearance(point, t) < radius
