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

from companion.core.compiled import compiled, inlined
from companion.core.grid import BoolGrid, Cell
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


def attraction(shape: tuple[int, int], goal: Cell, gain: float) -> FloatArray:
    """``P_g = C * |p - p_goal|`` at every cell centre (the centres' half-offsets cancel), as
    numpy arrays: the formula the compiled field is checked against."""
    height, width = shape
    dx = np.arange(width, dtype=np.float64) - goal[0]
    dy = np.arange(height, dtype=np.float64) - goal[1]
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
    return _taxicab(np.ascontiguousarray(occupied))


ROW_PADDING = 16
"""Spare float32s at the end of each row of the transform's work array (a cache line): with
rows of a power of two bytes, a column's cells all fall in the same few cache sets, and the
passes down the columns missed the cache at every row (512^2: 2.1 -> 0.54 ms, 256^2: 350 ->
104 us)."""


@compiled("float32[:, ::1](boolean[:, ::1])")
def _taxicab(occupied: BoolGrid) -> npt.NDArray[np.float32]:
    """The taxicab distance transform as two 1-D ones (the L1 metric separates): the distance
    along each column (a pass down and one up, row by row so a pass runs over whole rows at
    once, in int32), then ``min over x' of column distance + |x - x'|`` along each row (a pass
    right and one left, column by column, in float32: exact for these whole numbers, and
    infinity needs no sentinel), on rows padded by :data:`ROW_PADDING`. 160^2: 47-54 -> 33-35
    us against transposing for the row passes; the obstacle test as a product vectorises where
    a branch did not."""
    height, width = occupied.shape
    blocked = occupied.view(np.uint8)
    far = np.int32(height + width)  # beyond any distance on the grid: no obstacle
    column = np.empty((height, width), dtype=np.int32)
    for x in range(width):
        column[0, x] = far * np.int32(1 - blocked[0, x])
    for y in range(1, height):
        for x in range(width):
            column[y, x] = min(column[y - 1, x] + 1, far) * np.int32(1 - blocked[y, x])
    for y in range(height - 2, -1, -1):
        for x in range(width):
            column[y, x] = min(column[y, x], column[y + 1, x] + 1)
    d = np.empty((height, width + ROW_PADDING), dtype=np.float32)
    for y in range(height):
        for x in range(width):
            d[y, x] = np.inf if column[y, x] >= far else column[y, x]
    one = np.float32(1.0)
    for x in range(1, width):
        for y in range(height):
            d[y, x] = min(d[y, x], d[y, x - 1] + one)
    for x in range(width - 2, -1, -1):
        for y in range(height):
            d[y, x] = min(d[y, x], d[y, x + 1] + one)
    out = np.empty((height, width), dtype=np.float32)
    for y in range(height):
        for x in range(width):
            out[y, x] = d[y, x]
    return out


@inlined
def potential_at(d: float, dx: float, dy: float, p_max: float, gain: float) -> float:
    """``P`` at a cell ``d`` from the nearest obstacle and ``(dx, dy)`` from the goal."""
    return p_max / (2.0 * d + 1.0) + gain * math.sqrt(dy * dy + dx * dx)


@compiled("float64[:, ::1](float32[:, ::1], int64, int64, float64, float64)")
def _potential(
    distance: npt.NDArray[np.float32], goal_x: int, goal_y: int, p_max: float, gain: float
) -> FloatArray:
    """``P = p_max / (1 + 2 d) + C |p - p_goal|`` at every cell, in one pass."""
    height, width = distance.shape
    total = np.empty((height, width))
    for y in range(height):
        for x in range(width):
            total[y, x] = potential_at(distance[y, x], x - goal_x, y - goal_y, p_max, gain)
    return total


@compiled("int64(float32[:, ::1], int64, int64)")
def raise_field(distance: npt.NDArray[np.float32], x: int, y: int) -> int:
    """:meth:`PotentialField.add_obstacle`'s update: a flood from the new obstacle over the cells
    whose distance it lowers (``P`` follows from the distance). A lowered cell has a neighbour
    one step nearer the obstacle that is lowered too (``d[w'] >= d[w] - 1 > |w - v| - 1 =
    |w' - v|``), so the flood finds them all and touches nothing else."""
    height, width = distance.shape
    queue = np.empty(height * width, dtype=np.int64)
    distance[y, x] = 0.0
    queue[0] = y * width + x
    head, tail = 0, 1
    while head < tail:
        cy, cx = queue[head] // width, queue[head] % width
        head += 1
        for nx, ny in ((cx + 1, cy), (cx - 1, cy), (cx, cy + 1), (cx, cy - 1)):
            if not (0 <= nx < width and 0 <= ny < height):
                continue
            l1 = abs(nx - x) + abs(ny - y)
            if l1 < distance[ny, nx]:
                distance[ny, nx] = l1
                queue[tail] = ny * width + nx
                tail += 1
    return tail


@dataclass(eq=False)
class PotentialField:
    """``P = p_max / (1 + 2 d_L1) + P_g`` on a grid, updated in place as obstacles are added.

    Held as the distance to the nearest obstacle, from which ``P`` follows cell by cell
    (:func:`potential_at`): the descent works ``P`` out at the cells it reads, and the whole
    grid of it (:attr:`total`) is made only when asked, for a picture."""

    config: FieldConfig
    goal: Cell
    distance: npt.NDArray[np.float32]
    """L1 cell distance to the nearest occupied cell."""

    @classmethod
    def build(cls, occupied: BoolGrid, goal: Cell, config: FieldConfig) -> PotentialField:
        """One distance transform."""
        return cls(config, goal, obstacle_distance(occupied))

    @property
    def total(self) -> FloatArray:
        """``P`` at every cell, in one pass."""
        c = self.config
        return _potential(self.distance, self.goal[0], self.goal[1], c.p_max, c.attraction_gain)

    @property
    def repulsion(self) -> FloatArray:
        """``P0 = max_i p_i``."""
        return repulsion(2.0 * self.distance, self.config.p_max)

    def add_obstacle(self, cell: Cell) -> int:
        """Occupy ``cell`` (a virtual obstacle) and raise the field where its repulsion is higher;
        only cells nearer to ``cell`` than to every other obstacle change. Returns how many."""
        return int(raise_field(self.distance, *cell))
