"""Jump point search (Harabor & Grastien 2011): A* whose successors are only the cells where an
optimal path may turn, on our grid (moves cost 1 and sqrt 2, no blocked corner cut).

Of the many equal-cost ways across open ground A* expands every cell; here a straight run goes on
until it reaches the goal or a cell with a *forced* neighbour, and a diagonal run until either
straight run from one of its cells finds one. Without corner cutting (the rules of Harabor &
Grastien 2014, and of Moving AI's benchmarks) a straight move into a cell forces the side cell
that is free where the cell behind it is blocked, and a diagonal move forces nothing: its own
legality needs both cells beside it free. The heuristic, the costs and the heap are A*'s
(``search.py``), so the lengths are the optimum too (tests: against A* and Moving AI's optimal
lengths); the path between two jump points is a straight or a diagonal line, filled in.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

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


@spliced
def _free(open_: BoolGrid, x: int, y: int) -> bool:
    """Whether ``(x, y)`` is free, on the grid's free cells framed by a blocked border
    (:func:`_framed`): a run tests three cells a step, and testing the edge as well took up
    to half of a search across open ground (squares-800-k50: 7.5 -> 4.0 ms)."""
    return bool(open_[y + 1, x + 1])


@inlined
def _framed(blocked: BoolGrid) -> BoolGrid:
    """The free cells of ``blocked`` with a border of blocked ones, ``[y + 1, x + 1]``."""
    height, width = blocked.shape
    open_ = np.zeros((height + 2, width + 2), dtype=np.bool_)
    for y in range(height):
        for x in range(width):
            open_[y + 1, x + 1] = not blocked[y, x]
    return open_


@spliced
def _run(open_: BoolGrid, x: int, y: int, dx: int, dy: int, gx: int, gy: int) -> int:
    """The jump point a straight run from ``(x, y)`` by ``(dx, dy)`` stops at (its index in the
    grid, not in the frame), or -1 when it meets a blocked cell or the edge first. A cell is
    one when a side cell is free and the one behind it, beside the cell the run came from, is
    blocked (a forced neighbour): the cells beside each step are those behind the next, so a
    step reads three cells, not five."""
    width: int = open_.shape[1] - 2
    sx, sy = abs(dy), abs(dx)  # the offset to one side; the other side is its negative
    one, other = _free(open_, x + sx, y + sy), _free(open_, x - sx, y - sy)
    while True:
        x, y = x + dx, y + dy
        if not _free(open_, x, y):
            return -1
        one_behind, other_behind = one, other
        one, other = _free(open_, x + sx, y + sy), _free(open_, x - sx, y - sy)
        if (x == gx and y == gy) or (one and not one_behind) or (other and not other_behind):
            return y * width + x


@inlined
def _jump(open_: BoolGrid, x: int, y: int, dx: int, dy: int, gx: int, gy: int) -> int:
    """The jump point from ``(x, y)`` in direction ``(dx, dy)``, or -1: a diagonal run stops
    at a cell from which either straight run it is made of finds one."""
    if dx == 0 or dy == 0:
        return _run(open_, x, y, dx, dy, gx, gy)
    width: int = open_.shape[1] - 2
    while True:
        ahead = _free(open_, x + dx, y + dy)
        if not (ahead and _free(open_, x + dx, y) and _free(open_, x, y + dy)):
            return -1  # blocked, or a corner it would cut
        x, y = x + dx, y + dy
        if x == gx and y == gy:
            return y * width + x
        if _run(open_, x, y, dx, 0, gx, gy) >= 0 or _run(open_, x, y, 0, dy, gx, gy) >= 0:
            return y * width + x


@inlined
def _directions(
    open_: BoolGrid, x: int, y: int, dx: int, dy: int, out: npt.NDArray[np.int64]
) -> int:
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
        if _free(open_, x + sx, y + sy) and not _free(open_, x + sx - dx, y + sy - dy):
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
    open_ = _framed(blocked)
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
        for k in range(_directions(open_, x, y, dx, dy, directions)):
            near = _jump(open_, x, y, directions[k, 0], directions[k, 1], gx, gy)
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
