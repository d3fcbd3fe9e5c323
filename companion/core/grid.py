"""The planning grid: square cells, 8-connected moves that never cut a blocked corner.

Cells are addressed ``(x, y)``: x the column, y the row, as in Moving AI ``.scen`` files. Arrays are
indexed ``[y, x]``. Cell centres are the only points a plan visits (the paper's tessellation).

Because a diagonal move needs both orthogonal cells free, two cells are joined by an 8-connected
path without corner cutting exactly when they are 4-connected: reachability is 4-connectivity.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

Cell = tuple[int, int]
BoolGrid = npt.NDArray[np.bool_]

SQRT2 = math.sqrt(2.0)
FOUR_CONNECTED = ndimage.generate_binary_structure(2, 1)
"""The cross: orthogonal neighbours only (made once; ``label`` would make it on every call)."""
MOVES: tuple[tuple[int, int], ...] = (
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
)
"""The 8 neighbour offsets (dx, dy), straight moves first."""


@dataclass(frozen=True, eq=False)
class Grid:
    """An occupancy grid; ``blocked[y, x]`` is True where the vehicle may not be."""

    blocked: BoolGrid

    def __post_init__(self) -> None:
        if self.blocked.ndim != 2 or self.blocked.dtype != np.bool_:
            raise ValueError("a grid is a 2-D boolean array")
        if 0 in self.blocked.shape:
            raise ValueError("a grid needs at least one cell")

    @property
    def width(self) -> int:
        return int(self.blocked.shape[1])

    @property
    def height(self) -> int:
        return int(self.blocked.shape[0])

    @property
    def cells(self) -> int:
        return int(self.blocked.size)

    def contains(self, cell: Cell) -> bool:
        x, y = cell
        return 0 <= x < self.width and 0 <= y < self.height

    def is_free(self, cell: Cell) -> bool:
        return self.contains(cell) and not bool(self.blocked[cell[1], cell[0]])

    def neighbours(
        self, cell: Cell, blocked: BoolGrid | None = None
    ) -> Iterator[tuple[Cell, float]]:
        """Free 8-neighbours of ``cell`` with the step length (1 or sqrt 2), no corner cutting.

        ``blocked`` overrides the grid's own occupancy (a planner's extra obstacles).
        """
        occ = self.blocked if blocked is None else blocked
        x, y = cell
        w, h = self.width, self.height
        for dx, dy in MOVES:
            nx, ny = x + dx, y + dy
            if not (0 <= nx < w and 0 <= ny < h) or occ[ny, nx]:
                continue
            if dx and dy:
                if occ[y, nx] or occ[ny, x]:
                    continue
                yield (nx, ny), SQRT2
            else:
                yield (nx, ny), 1.0


STEP_COSTS: tuple[float, ...] = tuple(SQRT2 if dx and dy else 1.0 for dx, dy in MOVES)


def move_masks(blocked: BoolGrid) -> npt.NDArray[np.uint8]:
    """Bit ``k`` of ``masks[y, x]`` is set when move ``MOVES[k]`` from ``(x, y)`` is legal.

    Vectorised over the grid, so searches look moves up instead of re-testing occupancy.
    """
    height, width = blocked.shape
    free = np.zeros((height + 2, width + 2), dtype=np.bool_)  # a blocked border of one cell
    free[1:-1, 1:-1] = ~blocked
    inner = free[1:-1, 1:-1]
    masks = np.zeros((height, width), dtype=np.uint8)
    for bit, (dx, dy) in enumerate(MOVES):
        target = free[1 + dy : 1 + dy + height, 1 + dx : 1 + dx + width]
        legal = inner & target
        if dx and dy:
            legal &= free[1 : 1 + height, 1 + dx : 1 + dx + width]
            legal &= free[1 + dy : 1 + dy + height, 1 : 1 + width]
        masks |= legal.astype(np.uint8) << bit
    return masks


def path_length(path: Sequence[Cell]) -> float:
    """Sum of step lengths in cells: 1 for a straight step, sqrt 2 for a diagonal one."""
    total = 0.0
    for (x0, y0), (x1, y1) in itertools.pairwise(path):
        total += SQRT2 if (x0 != x1 and y0 != y1) else 1.0
    return total


def components(blocked: BoolGrid) -> npt.NDArray[np.int32]:
    """Label the free space's 4-connected components (0 on blocked cells)."""
    labels, _ = ndimage.label(~blocked, structure=FOUR_CONNECTED)
    return np.asarray(labels, dtype=np.int32)


def connected(blocked: BoolGrid, a: Cell, b: Cell) -> bool:
    """True if free cells ``a`` and ``b`` are joined by a legal path."""
    labels = components(blocked)
    la = labels[a[1], a[0]]
    return bool(la != 0 and la == labels[b[1], b[0]])
