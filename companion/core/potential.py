"""The paper's artificial potential field on a grid (the seed paper; docs/method.md).

- Attraction:  ``P_g(x, y) = C * sqrt((x - x_goal)^2 + (y - y_goal)^2)``.
- Repulsion of one obstacle (Hwang & Ahuja 1992): ``p = p_max / (1 + g)``, with ``g`` the sum
  of ``g_i + |g_i|`` over the obstacle's faces, ``g_i`` positive outside face ``i``.
- Boundary term: ``P_HA = 1 / (delta + sum_i (g_i + |g_i|))`` over the workspace's faces:
  ``1/delta`` everywhere inside, so it changes no decision and is not added to ``P`` (nor does
  the paper add it).
- Total: ``P = P0 + P_g`` with ``P0 = max_i p_i``.

For square obstacles on cells, ``g = 2 * d_L1`` (the Manhattan cell distance to the obstacle's
cells), so ``P0 = p_max / (1 + 2 * d_L1)`` with ``d_L1`` the distance to the nearest occupied cell:
one taxicab distance transform gives the whole repulsive field, whatever the number of obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from pydantic import Field
from scipy import ndimage

from companion.core.grid import FOUR_CONNECTED, BoolGrid, Cell
from companion.core.polygon import ConvexPolygon
from companion.core.section import Section

FloatArray = npt.NDArray[np.float64]


class FieldConfig(Section):
    """Constants of the paper's potential field (docs/method.md)."""

    attraction_gain: float = Field(
        1.0, gt=0, description="C: attractive potential per cell of distance to the goal [1/cell]"
    )
    p_max: float = Field(
        3.0,
        gt=0,
        description=(
            "repulsive potential on an obstacle cell, p_max [potential]; above 1.5 * sqrt(2) * C "
            "an obstacle is always a local peak of P, and larger values lengthen detours"
        ),
    )
    delta: float = Field(
        0.2, gt=0, description="delta of the boundary term P_HA = 1/(delta + sum) [potential^-1]"
    )
    obstacle_side: float = Field(
        1.0, gt=0, description="side l of a square obstacle placed by its centre [cells]"
    )


def attraction(
    shape: tuple[int, int], goal: Cell, gain: float, corner: Cell = (0, 0)
) -> FloatArray:
    """``P_g = C * |p - p_goal|`` at every cell centre (the centres' half-offsets cancel).

    ``shape`` cells from ``corner``: the whole grid by default, or a window of it.
    """
    height, width = shape
    dx = np.arange(corner[0], corner[0] + width, dtype=np.float64) - goal[0]
    dy = np.arange(corner[1], corner[1] + height, dtype=np.float64) - goal[1]
    pull = np.add.outer(dy * dy, dx * dx)
    np.sqrt(pull, out=pull)
    pull *= gain
    return pull


def g_square(
    x: FloatArray | float, y: FloatArray | float, centre: tuple[float, float], side: float
) -> FloatArray:
    """Hwang-Ahuja ``g`` of a square of side ``l`` centred ``(x0, y0)``, as the paper writes it.

    ``(x, y)`` is a cell's lower-left corner index: ``g`` is 0 on the square's own cells and
    ``2 * d_L1`` elsewhere (docs/method.md).
    """
    x0, y0 = centre
    half = side / 2.0
    terms = (x0 - half - x, x - x0 - half + 1.0, y0 - half - y, y - y0 - half + 1.0)
    return np.asarray(sum(t + np.abs(t) for t in terms), dtype=np.float64)


def g_polygon(x: FloatArray | float, y: FloatArray | float, polygon: ConvexPolygon) -> FloatArray:
    """Hwang-Ahuja ``g = sum_i (g_i + |g_i|)`` of a convex polygon: 0 inside, grows outside."""
    g_i = polygon.face_functions(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    return np.asarray(np.sum(g_i + np.abs(g_i), axis=0), dtype=np.float64)


def repulsion(g: npt.NDArray[np.floating[Any]], p_max: float) -> FloatArray:
    """``p = p_max / (1 + g)``."""
    return np.asarray(p_max / (1.0 + g), dtype=np.float64)


def boundary_term(
    x: FloatArray | float, y: FloatArray | float, workspace: ConvexPolygon, delta: float
) -> FloatArray:
    """The paper's ``P_HA = 1 / (delta + sum_i (g_i + |g_i|))`` over the workspace's faces."""
    return 1.0 / (delta + g_polygon(x, y, workspace))


def add_square(occupied: BoolGrid, centre: tuple[float, float], side: float) -> None:
    """Mark the cells ``[y, x]`` of a cell-aligned square of side ``l`` centred ``(x0, y0)``."""
    x0, y0 = centre
    lo_x, lo_y = x0 - side / 2.0, y0 - side / 2.0
    if not (math.isclose(lo_x, round(lo_x)) and math.isclose(lo_y, round(lo_y))):
        raise ValueError(
            f"square of side {side} at ({x0}, {y0}) is not aligned with cell corners; "
            "use a half-integer centre for an odd side, an integer centre for an even side"
        )
    n = round(side)
    if not math.isclose(side, n) or n < 1:
        raise ValueError(f"square side {side} must be a whole number of cells")
    x, y = round(lo_x), round(lo_y)
    occupied[max(y, 0) : max(y + n, 0), max(x, 0) : max(x + n, 0)] = True


def obstacle_distance(occupied: BoolGrid) -> npt.NDArray[np.float32]:
    """``d_L1`` from every cell to the nearest occupied one (inf where nothing is occupied).

    float32 holds these whole numbers exactly (below 2**24) and infinity, at half the memory.
    """
    if not occupied.any():
        return np.full(occupied.shape, np.inf, dtype=np.float32)
    d = ndimage.distance_transform_cdt(~occupied, metric=FOUR_CONNECTED)  # taxicab
    return d.astype(np.float32)


@dataclass(eq=False)
class PotentialField:
    """``P = p_max / (1 + 2 d_L1) + P_g`` on a grid, updated in place as obstacles are added."""

    config: FieldConfig
    goal: Cell
    distance: npt.NDArray[np.float32]
    """L1 cell distance to the nearest occupied cell."""
    total: FloatArray

    @classmethod
    def build(cls, occupied: BoolGrid, goal: Cell, config: FieldConfig) -> PotentialField:
        """One distance transform; the arrays are computed in place (fresh pages are costly)."""
        distance = obstacle_distance(occupied)
        total = np.multiply(distance, 2.0, dtype=np.float64)
        total += 1.0
        np.divide(config.p_max, total, out=total)  # p_max / (1 + 2 d)
        total += attraction(occupied.shape, goal, config.attraction_gain)
        return cls(config, goal, distance, total)

    @property
    def repulsion(self) -> FloatArray:
        """``P0 = max_i p_i``."""
        return repulsion(2.0 * self.distance, self.config.p_max)

    def add_obstacle(self, cell: Cell) -> int:
        """Occupy ``cell`` (a virtual obstacle) and raise the field where its repulsion is higher.

        Only cells nearer to ``cell`` than to every other obstacle change. They lie within the
        current largest distance of ``cell`` (a changed cell has ``|w - v|_1 < d[w] <= max d``),
        so the update touches that window only. Returns how many cells changed.
        """
        x, y = cell
        height, width = self.distance.shape
        reach = self.distance.max()
        r = width + height if math.isinf(reach) else int(reach)
        x0, x1 = max(x - r, 0), min(x + r + 1, width)
        y0, y1 = max(y - r, 0), min(y + r + 1, height)
        dx = np.abs(np.arange(x0, x1, dtype=np.float64) - x)
        dy = np.abs(np.arange(y0, y1, dtype=np.float64) - y)
        l1 = dy[:, None] + dx[None, :]
        window = self.distance[y0:y1, x0:x1]
        closer = l1 < window
        window[closer] = l1[closer]
        p = repulsion(2.0 * l1[closer], self.config.p_max)
        pull = attraction((y1 - y0, x1 - x0), self.goal, self.config.attraction_gain, (x0, y0))
        self.total[y0:y1, x0:x1][closer] = p + pull[closer]
        return int(np.count_nonzero(closer))
