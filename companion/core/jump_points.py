"""Jump point search (Harabor & Grastien 2011): A* whose successors are only the cells where an
optimal path may turn, on our grid (moves cost 1 and sqrt 2, no blocked corner cut).

Of the many equal-cost ways across open ground A* expands every cell; here a straight run goes on
until it reaches the goal or a cell with a *forced* neighbour, and a diagonal run until either
straight run from one of its cells finds one. Without corner cutting (the rules of Harabor &
Grastien 2014, and of Moving AI's benchmarks) a straight move into a cell forces the side cell
that is free where the cell behind it is blocked, and a diagonal move forces nothing: its own
legality needs both cells beside it free. The heuristic, the costs and the heap are A*'s
(``search.py``), so the lengths are the optimum too (tests: against A* and Moving AI's optimal
lengths); the path between two jump points is a straight or a diagonal line, filled in. A
straight run reads the grid as bits, 64 cells a word (:func:`_stop`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import numpy as np
import numpy.typing as npt
from numba.cpython.unsafe import numbers

from companion.core.compiled import compiled, inlined, spliced
from companion.core.grid import STEPS, BoolGrid, Cell, Grid
from companion.core.heap import pop as heap_pop
from companion.core.heap import push as heap_push
from companion.core.planning import PlanResult, check_endpoints
from companion.core.search import octile, scratch, searched, walked_back

NAME = "jps"


def jump_point_search(grid: Grid, start: Cell, goal: Cell) -> PlanResult:
    """Shortest 8-connected path without corner cutting, or ``unreachable``."""
    check_endpoints(grid, start, goal)
    ends = np.array([*start, *goal], dtype=np.int64)
    return searched(NAME, start, _search(np.ascontiguousarray(grid.blocked), ends))


Lines = npt.NDArray[np.uint64]
"""A grid's free cells as bits, a row of 64-bit words per line (:func:`_lines`)."""

Count = Callable[[np.uint64], np.uint64]
trailing_zeros = cast(Count, numbers.trailing_zeros)  # LLVM's cttz and ctlz: one instruction
leading_zeros = cast(Count, numbers.leading_zeros)
ALL = np.uint64(0xFFFF_FFFF_FFFF_FFFF)
ONE = np.uint64(1)


@inlined
def _lines(blocked: BoolGrid, across: bool) -> Lines:
    """The free cells of ``blocked`` framed by blocked ones, as bits: line ``y + 1`` holds row
    ``y`` with cell ``x`` at bit ``x + 1`` (``across``: line ``x + 1`` holds column ``x``), bit
    ``i`` of a line at bit ``i % 64`` of its word ``i // 64``. A run then tests 64 cells in a
    few word operations (:func:`_stop`); with the frame it never tests the edge. Built a word
    at a time (a 256^2 grid's rows 8 us, its columns 19)."""
    height, width = blocked.shape
    count, length = (width, height) if across else (height, width)
    lines = np.zeros((count + 2, (length + 2 + 63) >> 6), dtype=np.uint64)
    for k in range(lines.shape[1]):
        first, end = max(64 * k, 1), min(64 * k + 64, length + 1)
        for line in range(count):
            word = np.uint64(0)
            for i in range(first, end):
                cell = blocked[i - 1, line] if across else blocked[line, i - 1]
                word |= (ONE - np.uint64(cell)) << np.uint64(i & 63)
            lines[line + 1, k] = word
    return lines


@spliced
def _free(rows: Lines, x: int, y: int) -> bool:
    """Whether ``(x, y)`` is free (``rows``: :func:`_lines` of the rows)."""
    x, y = x + 1, y + 1
    return bool((rows[y, x >> 6] >> np.uint64(x & 63)) & ONE)


@spliced
def _stop(lines: Lines, line: int, start: int, step: int, goal: int) -> int:
    """Along ``line`` from bit ``start`` by ``step`` (1 or -1), the first cell that is blocked
    (-1), the goal (bit ``goal``; -1 when it is not on the line) or a jump point: a cell whose
    side cell, on a line either side, is free where the one behind it is blocked. A word of
    the three lines gives its 64 cells' stops at once, ``~free | side & ~side_behind``; the
    first is the lowest set bit going up, the highest going down."""
    zero, last = np.uint64(0), lines.shape[1] - 1
    k, bit = (start + step) >> 6, np.uint64((start + step) & 63)
    mask = ALL << bit if step > 0 else ALL >> (np.uint64(63) - bit)
    while True:
        here, forced = lines[line, k], zero
        for side in (line - 1, line + 1):
            cells = lines[side, k]
            carry = lines[side, k - step] if 0 <= k - step <= last else zero
            if step > 0:
                behind = (cells << ONE) | (carry >> np.uint64(63))
            else:
                behind = (cells >> ONE) | ((carry & ONE) << np.uint64(63))
            forced |= cells & ~behind
        stops = (~here | forced) & mask
        if stops != zero:
            if step > 0:
                stop = (k << 6) + int(trailing_zeros(stops))
            else:
                stop = (k << 6) + 63 - int(leading_zeros(stops))
            if (goal - start) * step > 0 and (stop - goal) * step >= 0:
                return goal
            return stop if (here >> np.uint64(stop & 63)) & ONE else -1
        k, mask = k + step, ALL


@spliced
def _run(rows: Lines, columns: Lines, x: int, y: int, dx: int, dy: int, gx: int, gy: int) -> int:
    """The jump point a straight run from ``(x, y)`` by ``(dx, dy)`` stops at (its index in the
    grid), or -1 when it meets a blocked cell or the edge first: along the row's bits, or the
    column's: block-based (Harabor & Grastien 2014). The same stops as a run reading three cells
    a step, in 0.52-0.78 x the time of a search on the square maps, 0.87-0.94 x on the random
    ones (``benchmarks/plan_speed.py``'s maps; every search the same, 3 000 random grids)."""
    width: int = columns.shape[0] - 2
    if dy == 0:
        lines, line, start, goal, step = rows, y + 1, x + 1, (gx + 1 if gy == y else -1), dx
    else:
        lines, line, start, goal, step = columns, x + 1, y + 1, (gy + 1 if gx == x else -1), dy
    stop = _stop(lines, line, start, step, goal)
    if stop < 0:
        return -1
    return y * width + stop - 1 if dy == 0 else (stop - 1) * width + x


@inlined
def _jump(rows: Lines, columns: Lines, x: int, y: int, dx: int, dy: int, gx: int, gy: int) -> int:
    """The jump point from ``(x, y)`` in direction ``(dx, dy)``, or -1: a diagonal run stops
    at a cell from which either straight run it is made of finds one."""
    if dx == 0 or dy == 0:
        return _run(rows, columns, x, y, dx, dy, gx, gy)
    width: int = columns.shape[0] - 2
    while True:
        ahead = _free(rows, x + dx, y + dy)
        if not (ahead and _free(rows, x + dx, y) and _free(rows, x, y + dy)):
            return -1  # blocked, or a corner it would cut
        x, y = x + dx, y + dy
        if x == gx and y == gy:
            return y * width + x
        if (
            _run(rows, columns, x, y, dx, 0, gx, gy) >= 0
            or _run(rows, columns, x, y, 0, dy, gx, gy) >= 0
        ):
            return y * width + x


@inlined
def _directions(rows: Lines, x: int, y: int, dx: int, dy: int, out: npt.NDArray[np.int64]) -> int:
    """The directions worth jumping in from ``(x, y)``, reached by ``(dx, dy)`` (``(0, 0)``: the
    start, all eight), into ``out``; returns how many. A diagonal arrival keeps its two straight
    parts and itself; a straight one keeps itself and, for each side cell it forces, that side
    and the diagonal towards it."""
    if dx == 0 and dy == 0:
        for k in range(8):
            out[k, 0], out[k, 1] = STEPS[k, 0], STEPS[k, 1]
        return 8
    if dx != 0 and dy != 0:
        out[0, 0], out[0, 1] = dx, 0
        out[1, 0], out[1, 1] = 0, dy
        out[2, 0], out[2, 1] = dx, dy
        return 3
    out[0, 0], out[0, 1] = dx, dy
    m = 1
    for side in (1, -1):
        sx, sy = (0, side) if dy == 0 else (side, 0)  # the side cell's offset
        if _free(rows, x + sx, y + sy) and not _free(rows, x + sx - dx, y + sy - dy):
            out[m, 0], out[m, 1] = sx, sy
            out[m + 1, 0], out[m + 1, 1] = dx + sx, dy + sy
            m += 2
    return m


@compiled("Tuple((int64[:, ::1], int64, int64))(boolean[:, ::1], int64[::1])")
def _search(
    blocked: BoolGrid, ends: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], int, int]:
    """:func:`jump_point_search` from ``ends[:2]`` to ``ends[2:]``: the path's ``(x, y)`` rows
    (none if unreachable), jump points expanded and pushed. A heap row is A*'s: ``f, -g, order,
    node``. A successor whose ``f`` is the expanded node's goes on a stack (``level``), popped
    before the heap: no entry there has a lower ``f``, and A* is optimal in any order among
    equal ``f`` (0.83-0.86 x the time on plan_speed's random maps)."""
    height, width = blocked.shape
    gx, gy = ends[2], ends[3]
    cost, parent, closed = scratch(height * width)
    rows, columns = _lines(blocked, False), _lines(blocked, True)
    source, target = ends[1] * width + ends[0], gy * width + gx
    cost[source] = 0.0
    heap = heap_push(np.empty((1024, 4)), 0, octile(ends[0], ends[1], gx, gy), 0, 0, source)
    directions = np.empty((8, 2), dtype=np.int64)
    level = np.empty(height * width, dtype=np.int64)  # nodes at the expanded node's f
    top, f_now = 0, 0.0
    size, pushed, expanded = 1, 0, 0
    while size > 0 or top > 0:
        if top > 0:
            top -= 1
            node = level[top]
            g = cost[node]
        else:
            g, node, f_now = -heap[0, 1], int(heap[0, 3]), heap[0, 0]
            heap_pop(heap, size)
            size -= 1
        if closed[node]:
            continue
        closed[node] = True
        if node == target:
            break
        expanded += 1
        y, x = node // width, node % width
        dx = dy = 0
        if parent[node] >= 0:
            px, py = parent[node] % width, parent[node] // width
            dx, dy = (x > px) - (x < px), (y > py) - (y < py)
        for k in range(_directions(rows, x, y, dx, dy, directions)):
            near = _jump(rows, columns, x, y, directions[k, 0], directions[k, 1], gx, gy)
            if near < 0 or closed[near]:
                continue
            nx, ny = near % width, near // width
            new = g + octile(x, y, nx, ny)  # a straight or a diagonal line: its exact cost
            if new >= cost[near]:
                continue
            cost[near] = new
            parent[near] = node
            pushed += 1
            f = new + octile(nx, ny, gx, gy)
            if f == f_now and top < level.shape[0]:
                level[top] = near
                top += 1
            else:
                heap = heap_push(heap, size, f, -new, pushed, near)
                size += 1
    if not closed[target]:
        return np.empty((0, 2), dtype=np.int64), expanded, pushed
    return walked_back(parent, source, target, width), expanded, pushed
