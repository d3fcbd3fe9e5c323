"""The true world: obstacles in the horizontal plane, exact signed distances, collisions.

Coordinates are ``[north, east]`` metres. Every shape answers ``distance(point, t)``: the signed
Euclidean distance from ``point`` to its surface at time ``t`` (negative inside). The vehicle
(a disc of radius ``r``) collides when the distance from its centre is below ``r``; its clearance
is that distance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from companion.polygon import ConvexPolygon

Vector2 = tuple[float, float]
SURFACE_SPACING_M = 0.25
"""Spacing of the simulated surface returns along a wall [m]."""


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

    def distance(self, point: Vector2, t: float) -> float:
        cn, ce = self.center_at(t)
        qn = abs(point[0] - cn) - self.size[0] / 2
        qe = abs(point[1] - ce) - self.size[1] / 2
        return math.hypot(max(qn, 0.0), max(qe, 0.0)) + min(max(qn, qe), 0.0)


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder (a disc in plan), possibly moving at constant velocity."""

    center: Vector2
    radius: float
    velocity: Vector2 = (0.0, 0.0)

    def center_at(self, t: float) -> Vector2:
        return moved(self.center, self.velocity, t)

    def distance(self, point: Vector2, t: float) -> float:
        cn, ce = self.center_at(t)
        return math.hypot(point[0] - cn, point[1] - ce) - self.radius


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

    def distance(self, point: Vector2, t: float) -> float:
        p = np.array(point, dtype=np.float64)
        g = self.shape.face_functions(p[0], p[1])
        if np.all(g <= 0.0):
            return float(g.max())
        a = self.shape.vertices
        b = np.roll(a, -1, axis=0)
        ab = b - a
        s = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
        nearest = a + s[:, None] * ab
        return float(np.min(np.hypot(*(p - nearest).T)))


@dataclass(frozen=True, eq=False)
class CellMap:
    """Blocked square cells: cell ``(x, y)`` covers north ``[y, y+1) r``, east ``[x, x+1) r``."""

    blocked: npt.NDArray[np.bool_]
    resolution: float
    _tree: cKDTree = field(init=False, repr=False)
    _centres: npt.NDArray[np.float64] = field(init=False, repr=False)
    _faces: npt.NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        padded = np.pad(self.blocked, 1, constant_values=False)
        inner = padded[1:-1, 1:-1]
        surface = inner & ~(
            padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
        )
        ys, xs = np.nonzero(surface)
        centres = (np.column_stack((ys, xs)) + 0.5) * self.resolution
        object.__setattr__(self, "_centres", centres)
        object.__setattr__(self, "_tree", cKDTree(centres if len(centres) else np.zeros((0, 2))))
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

    def occupied(self, point: Vector2) -> bool:
        y, x = int(point[0] // self.resolution), int(point[1] // self.resolution)
        h, w = self.blocked.shape
        return 0 <= y < h and 0 <= x < w and bool(self.blocked[y, x])

    def distance(self, point: Vector2, t: float = 0.0) -> float:
        """Exact distance to the nearest blocked cell (negative, to its edge, inside one)."""
        half = self.resolution / 2
        if self.occupied(point):
            qn = abs(point[0] % self.resolution - half) - half
            qe = abs(point[1] % self.resolution - half) - half
            return max(qn, qe)
        if not len(self._centres):
            return math.inf
        nearest, _ = self._tree.query(point)
        candidates = self._tree.query_ball_point(point, nearest + half * math.sqrt(2.0))
        q = np.abs(self._centres[candidates] - np.asarray(point)) - half
        return float(np.min(np.hypot(np.maximum(q[:, 0], 0), np.maximum(q[:, 1], 0))))


Shape = Box | Cylinder | Polygon


@dataclass(frozen=True)
class World:
    """Every obstacle of a scenario."""

    shapes: Sequence[Shape] = ()
    cells: CellMap | None = None

    def clearance(self, point: Vector2, t: float) -> float:
        """Signed distance from ``point`` to the nearest obstacle surface at time ``t``."""
        nearest = min((s.distance(point, t) for s in self.shapes), default=math.inf)
        if self.cells is not None:
            nearest = min(nearest, self.cells.distance(point, t))
        return nearest

    def collides(self, point: Vector2, radius: float, t: float) -> bool:
        return self.clearance(point, t) < radius
