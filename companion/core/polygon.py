"""Convex polygons as intersections of half-planes, and their rasterisation onto grid cells.

Each face ``i`` is the line ``n_i . p = c_i`` with ``n_i`` the unit outward normal, so
``g_i(p) = n_i . p - c_i`` is the signed Euclidean distance to the face: positive outside it,
zero on it, negative inside. This is the linear face function of Hwang and Ahuja (1992).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ConvexPolygon:
    """A convex polygon given by its vertices ``(x, y)`` in either winding."""

    normals: FloatArray
    """(k, 2) unit outward normals, one per face."""
    offsets: FloatArray
    """(k,) face offsets: face i is ``normals[i] . p == offsets[i]``."""
    vertices: FloatArray
    """(k, 2) the vertices, counter-clockwise."""

    @classmethod
    def from_vertices(cls, vertices: Sequence[Sequence[float]]) -> ConvexPolygon:
        v = np.asarray(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
            raise ValueError("a polygon needs at least 3 vertices of 2 coordinates each")
        if not np.all(np.isfinite(v)):
            raise ValueError("polygon vertices must be finite numbers")
        edges = np.roll(v, -1, axis=0) - v
        area2 = float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
        if abs(area2) < 1e-12:
            raise ValueError("polygon has no area (its vertices are collinear)")
        if area2 < 0:  # make it counter-clockwise
            v = v[::-1].copy()
            edges = np.roll(v, -1, axis=0) - v
        cross = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
        if np.any(cross < -1e-12):
            raise ValueError("polygon is not convex (split it into convex parts)")
        lengths = np.hypot(edges[:, 0], edges[:, 1])
        if np.any(lengths < 1e-12):
            raise ValueError("polygon has repeated vertices")
        normals = np.column_stack((edges[:, 1], -edges[:, 0])) / lengths[:, None]
        offsets = np.einsum("ij,ij->i", normals, v)
        return cls(normals, offsets, v)

    @classmethod
    def rectangle(cls, x0: float, y0: float, x1: float, y1: float) -> ConvexPolygon:
        """The axis-aligned rectangle with corners ``(x0, y0)`` and ``(x1, y1)``."""
        return cls.from_vertices([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])

    def face_functions(self, x: FloatArray, y: FloatArray) -> FloatArray:
        """``g_i`` at every point: an array of shape ``(k, *x.shape)``."""
        nx = self.normals[:, 0].reshape((-1,) + (1,) * np.ndim(x))
        ny = self.normals[:, 1].reshape((-1,) + (1,) * np.ndim(x))
        c = self.offsets.reshape((-1,) + (1,) * np.ndim(x))
        return np.asarray(nx * x + ny * y - c, dtype=np.float64)

    def cells(
        self,
        shape: tuple[int, int],
        resolution: float = 1.0,
        origin: tuple[float, float] = (0.0, 0.0),
    ) -> npt.NDArray[np.bool_]:
        """Cells ``[y, x]`` whose square overlaps the polygon's interior (conservative).

        Cell ``(i, j)`` spans ``origin + resolution * [i, i+1) x [j, j+1)``. Exact by the
        separating-axis theorem: a cell and the polygon overlap unless some axis (x, y, or a face
        normal) separates their projections.
        """
        height, width = shape
        cx = origin[0] + (np.arange(width) + 0.5) * resolution
        cy = origin[1] + (np.arange(height) + 0.5) * resolution
        half = 0.5 * resolution
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        inside_x = (cx + half > lo[0]) & (cx - half < hi[0])
        inside_y = (cy + half > lo[1]) & (cy - half < hi[1])
        mask = inside_y[:, None] & inside_x[None, :]
        gx, gy = np.meshgrid(cx, cy)
        reach = half * (np.abs(self.normals[:, 0]) + np.abs(self.normals[:, 1]))
        g = self.face_functions(gx, gy)
        mask &= np.all(g < reach.reshape(-1, 1, 1), axis=0)
        return np.asarray(mask, dtype=np.bool_)
