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
from typing import cast

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from companion.core.compiled import compiled, inlined

Cell = tuple[int, int]
BoolGrid = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]


def cells_of(rows: npt.NDArray[np.int64]) -> tuple[Cell, ...]:
    """The ``(x, y)`` rows of an array as cells of Python ints, through one ``tolist``: a path
    of 750 cells in 0.13 ms, where ``int()`` of each row's numpy scalars took 1 ms."""
    return cast("tuple[Cell, ...]", tuple(map(tuple, rows.tolist())))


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
STEPS = np.array(MOVES)
""":data:`MOVES` as an array, for compiled code."""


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


@inlined
def legal_move(blocked: BoolGrid, x: int, y: int, dx: int, dy: int) -> bool:
    """:meth:`Grid.neighbours`' rule for compiled code: the move from ``(x, y)`` by ``(dx, dy)``
    stays inside, lands on a free cell and cuts no blocked corner."""
    height, width = blocked.shape
    nx, ny = x + dx, y + dy
    if not (0 <= nx < width and 0 <= ny < height) or blocked[ny, nx]:
        return False
    return dx == 0 or dy == 0 or not (blocked[y, nx] or blocked[ny, x])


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


def region(blocked: BoolGrid, start: Cell) -> BoolGrid:
    """The free cells joined to free ``start``: its component (labelling is C's two raster
    passes, cheaper than a flood when the region is most of the grid, as in the open)."""
    labels = components(blocked)
    return np.asarray(labels == labels[start[1], start[0]])


ORTHOGONAL_COST, DIAGONAL_COST = 5, 7
"""Integer step costs for :func:`travel`: 7/5 is sqrt 2 within 1 %."""


def travel(blocked: BoolGrid, start: Cell) -> FloatArray:
    """Length in cells of the shortest legal path from free ``start`` to every cell (octile
    moves without corner cutting, a diagonal 1.4), inf where none joins: what going round an
    obstacle costs, where the straight line goes through it. Dial's bucket queue on the
    integer costs (5 and 7): every cell once, no heap; each cell's legal moves looked up in
    :func:`move_masks` (0.8-1.2 ms over a 160^2 window, where testing them took 1.6-1.8)."""
    masks = move_masks(blocked).ravel()
    steps = _travel(masks, blocked.shape[1], start[0], start[1]).reshape(blocked.shape)
    out = steps / ORTHOGONAL_COST
    out[steps < 0] = np.inf
    return out


def open_travel(dx: npt.NDArray[np.int64], dy: npt.NDArray[np.int64]) -> FloatArray:
    """:func:`travel`'s length over ``(dx, dy)`` cells with nothing in the way: ``max + 0.4
    min`` of ``|dx|, |dy|``, the octile line at its 7/5 diagonal. What :func:`travel` gives
    beyond it is the detour the obstacles force."""
    ax, ay = np.abs(dx), np.abs(dy)
    extra = (DIAGONAL_COST - ORTHOGONAL_COST) / ORTHOGONAL_COST
    return np.asarray(np.maximum(ax, ay) + extra * np.minimum(ax, ay), dtype=np.float64)


@compiled("int64[::1](uint8[::1], int64, int64, int64)")
def _travel(masks: npt.NDArray[np.uint8], width: int, sx: int, sy: int) -> npt.NDArray[np.int64]:
    """:func:`travel` in integer costs, row-major, -1 where unreachable, from the legal moves'
    bits of each cell (``masks``, row-major, rows of ``width``). A ring of eight buckets (one
    per cost modulo 8, more than the dearest step) holds each cell once per distance it is
    given; no division in the loop."""
    n = masks.shape[0]
    offset = np.empty(8, dtype=np.int64)  # a move as a step along the row-major cells
    price = np.empty(8, dtype=np.int64)
    for k in range(8):
        dx, dy = STEPS[k, 0], STEPS[k, 1]
        offset[k] = dy * width + dx
        price[k] = DIAGONAL_COST if dx != 0 and dy != 0 else ORTHOGONAL_COST
    cost = np.full(n, -1, dtype=np.int64)
    queue = np.empty((8, n), dtype=np.int64)
    head = np.zeros(8, dtype=np.int64)
    count = np.zeros(8, dtype=np.int64)
    cost[sy * width + sx] = 0
    queue[0, 0] = sy * width + sx
    count[0] = waiting = 1
    d = 0
    while waiting > 0:
        b = d & 7
        while count[b] > 0:
            node = queue[b, head[b]]
            head[b] = head[b] + 1 if head[b] + 1 < n else 0
            count[b] -= 1
            waiting -= 1
            if cost[node] != d:
                continue  # given a shorter distance since it was queued here
            legal = masks[node]
            for k in range(8):
                if not (legal >> k) & 1:
                    continue
                near = node + offset[k]
                new = d + price[k]
                if cost[near] < 0 or new < cost[near]:
                    cost[near] = new
                    nb = new & 7
                    at = head[nb] + count[nb]
                    queue[nb, at if at < n else at - n] = near
                    count[nb] += 1
                    waiting += 1
        d += 1
    return cost


def connected(blocked: BoolGrid, a: Cell, b: Cell) -> bool:
    """True if free cells ``a`` and ``b`` are joined by a legal path.

    Two greedy floods, one from each end, take turns, each visiting next its cell nearest the
    other end, and stop when they meet (joined) or one runs out of cells (not). In the open
    they meet after about a straight line's cells, where labelling visits the whole grid.
    """
    return bool(_connected(np.ascontiguousarray(blocked), a[0], a[1], b[0], b[1]))


@compiled("boolean(boolean[:, ::1], int64, int64, int64, int64)")
def _connected(blocked: BoolGrid, ax: int, ay: int, bx: int, by: int) -> bool:
    """:func:`connected`'s floods, each queued in buckets by its taxicab distance to the other
    end: a small integer, so a push and a pop take a step each where a heap's took a sift (the
    check was 0.27 ms at 200^2 in the open, most of a plan there)."""
    if ax == bx and ay == by:
        return True
    height, width = blocked.shape
    mark = np.zeros(height * width, dtype=np.int8)  # 1: reached from a, 2: from b
    following = np.empty(height * width, dtype=np.int64)  # the next cell in its bucket
    heads = np.full((2, width + height), -1, dtype=np.int64)  # the first cell of each bucket
    lowest = np.zeros(2, dtype=np.int64)  # no bucket below is filled
    queued = np.zeros(2, dtype=np.int64)
    toward = np.array([[bx, by], [ax, ay]], dtype=np.int64)
    for side, at in enumerate((ay * width + ax, by * width + bx)):
        key = abs(at % width - toward[side, 0]) + abs(at // width - toward[side, 1])
        mark[at], following[at], heads[side, key] = side + 1, -1, at
        lowest[side], queued[side] = key, 1
    while True:
        for side in range(2):
            while heads[side, lowest[side]] == -1:
                lowest[side] += 1
            at = heads[side, lowest[side]]
            heads[side, lowest[side]] = following[at]
            queued[side] -= 1
            y, x = at // width, at % width
            for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
                if not (0 <= nx < width and 0 <= ny < height) or blocked[ny, nx]:
                    continue
                near = ny * width + nx
                if mark[near] == 2 - side:
                    return True  # the other end's flood was here
                if mark[near] == 0:
                    key = abs(nx - toward[side, 0]) + abs(ny - toward[side, 1])
                    mark[near], following[near], heads[side, key] = side + 1, heads[side, key], near
                    lowest[side] = min(lowest[side], key)
                    queued[side] += 1
            if queued[side] == 0:
                return False


def goal_side(blocked: BoolGrid, seeds: Sequence[Cell], goal: Cell) -> list[bool]:
    """Which of the free ``seeds`` (1 to 15) are joined to ``goal``, which must be joined to one
    of them at least (the descent's cell was: its neighbours are the seeds, the cell now blocked).

    Floods from the seeds take turns, one cell each; floods that meet are one region, a region
    whose floods run dry is closed. They stop once the region that reached the goal's cell is
    the only one left open, or a single region is left open at all, which must then hold the
    goal. The work is about the size of the smaller regions, not of the grid: a pocket beside a
    wall costs its own cells, and no labels are made.
    """
    if not 0 < len(seeds) < 16:
        raise ValueError(f"{len(seeds)} seeds: goal_side() floods 1 to 15 at once")
    cells = np.array([*seeds, goal], dtype=np.int64)
    return [bool(j) for j in goal_side_of(np.ascontiguousarray(blocked), cells)]


@inlined
def _region(root: npt.NDArray[np.int64], f: int) -> int:
    """The region flood ``f`` belongs to (union-find's root)."""
    while root[f] != f:
        f = root[f]
    return f


@inlined
def _open(
    root: npt.NDArray[np.int64],
    head: npt.NDArray[np.int64],
    tail: npt.NDArray[np.int64],
    region: int,
) -> bool:
    """Some flood of ``region`` has cells left to visit."""
    for f in range(root.shape[0]):  # noqa: SIM110 (numba compiles the loop, not a generator)
        if _region(root, f) == region and head[f] < tail[f]:
            return True
    return False


@inlined
def _goal_region(
    root: npt.NDArray[np.int64],
    head: npt.NDArray[np.int64],
    tail: npt.NDArray[np.int64],
    reached: int,
) -> int:
    """The goal's region once the floods say it, else -1. ``reached`` is the flood that marked
    the goal's cell (-1: none yet): its region is the goal's once every other is closed or it
    is; before, a region left open alone is."""
    goal = _region(root, reached) if reached >= 0 else -1
    if goal >= 0 and not _open(root, head, tail, goal):
        return goal  # all of the goal's region is known: no other can hold it
    alone = -1
    for s in range(root.shape[0]):
        r = _region(root, s)
        if r != goal and _open(root, head, tail, r):
            if goal >= 0 or (alone >= 0 and r != alone):
                return -1
            alone = r
    return goal if goal >= 0 else alone


@compiled("boolean[:](boolean[:, ::1], int64[:, ::1])")
def goal_side_of(blocked: BoolGrid, cells: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
    """:func:`goal_side` for compiled callers: ``cells`` are the seeds then the goal, ``(x, y)``
    rows."""
    height, width = blocked.shape
    seeds = cells.shape[0] - 1
    goal_at = cells[seeds, 1] * width + cells[seeds, 0]
    mark = np.zeros(height * width, dtype=np.int8)  # 1 + the flood that reached the cell first
    queue = np.empty((seeds, height * width), dtype=np.int32)
    head = np.zeros(seeds, dtype=np.int64)
    tail = np.zeros(seeds, dtype=np.int64)
    root = np.arange(seeds)  # union-find: floods that met are one region
    for f in range(seeds):
        at = cells[f, 1] * width + cells[f, 0]
        if mark[at]:
            root[_region(root, f)] = _region(root, mark[at] - 1)
            continue
        mark[at] = f + 1
        queue[f, 0] = at
        tail[f] = 1
    goal = _goal_region(root, head, tail, mark[goal_at] - 1)
    flooding = True
    while goal < 0 and flooding:
        flooding = changed = False  # only a flood run dry, two met or the goal reached can settle
        for f in range(seeds):
            if head[f] == tail[f]:
                continue
            flooding = True
            at = queue[f, head[f]]
            head[f] += 1
            y, x = at // width, at % width
            for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
                if not (0 <= nx < width and 0 <= ny < height) or blocked[ny, nx]:
                    continue
                near = ny * width + nx
                if mark[near] == 0:
                    mark[near] = f + 1
                    queue[f, tail[f]] = near
                    tail[f] += 1
                    changed |= near == goal_at
                elif _region(root, mark[near] - 1) != _region(root, f):
                    root[_region(root, mark[near] - 1)] = _region(root, f)
                    changed = True
            changed |= head[f] == tail[f]
        if changed:
            goal = _goal_region(root, head, tail, mark[goal_at] - 1)
    out = np.empty(seeds, dtype=np.bool_)
    for s in range(seeds):
        out[s] = _region(root, s) == goal
    return out
