"""Best-first search on the grid graph (binary heap), shared by A* and Dijkstra.

Expands nodes in order of ``f = g + h`` (Hart, Nilsson & Raphael 1968); with ``h = 0`` it is
Dijkstra (1959). Ties on ``f`` go to the larger ``g`` (deeper first), then to insertion order,
so the result is deterministic. Both are optimal with a consistent heuristic. The search runs
compiled (``compiled.py``) on the heap of ``heap.py``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from companion.core.compiled import compiled, inlined
from companion.core.grid import SQRT2, STEPS, BoolGrid, Cell, Grid, cells_of, legal_move
from companion.core.heap import pop as heap_pop
from companion.core.heap import push as heap_push
from companion.core.planning import PlanResult, check_endpoints

SQRT2_MINUS_2 = SQRT2 - 2.0


@compiled("float64(int64, int64, int64, int64)")
def octile(x: int, y: int, gx: int, gy: int) -> float:
    """Exact cost in free space with 8 moves: ``max + (sqrt 2 - 1) min`` of ``|dx|, |dy|``."""
    dx, dy = abs(x - gx), abs(y - gy)
    return dx + dy + SQRT2_MINUS_2 * min(dx, dy)


def search(grid: Grid, start: Cell, goal: Cell, name: str, weight: float) -> PlanResult:
    """Shortest 8-connected path without corner cutting, or ``unreachable``; the heuristic is
    ``weight`` times :func:`octile` (1: A*, 0: Dijkstra)."""
    check_endpoints(grid, start, goal)
    blocked = np.ascontiguousarray(grid.blocked)
    ends = np.array([*start, *goal], dtype=np.int64)
    return searched(name, start, search_kernel(blocked, ends, weight))


def searched(name: str, start: Cell, found: tuple[npt.NDArray[np.int64], int, int]) -> PlanResult:
    """A search kernel's path (none: unreachable) and its counts of cells expanded and pushed,
    as ``name``'s plan."""
    path, expanded, pushed = found
    stats = {"nodes_expanded": int(expanded), "nodes_pushed": int(pushed)}
    if path.shape[0] == 0:
        detail = "no path joins start and goal (the search exhausted the reachable cells)"
        return PlanResult(name, False, (start,), "unreachable", detail, stats=stats)
    return PlanResult(name, True, cells_of(path), stats=stats)


def astar(grid: Grid, start: Cell, goal: Cell) -> PlanResult:
    """A*: optimal with the octile heuristic, consistent for 8 moves costing 1 and sqrt 2."""
    return search(grid, start, goal, "astar", 1.0)


@inlined
def scratch(
    n: int,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """A search's cost (inf), parent (-1) and closed (False) for ``n`` cells, in one allocation:
    as three, glibc gave each its own pages at every search from 256^2 up and handed them back
    at its end (3.5 ms of page faults a search at 512^2, 0.13 ms as one)."""
    block = np.empty(2 * n + (n + 7) // 8, dtype=np.int64)
    parent, cost = block[:n], block[n : 2 * n].view(np.float64)
    closed = block[2 * n :].view(np.bool_)[:n]
    parent[:] = -1
    cost[:] = np.inf
    closed[:] = False
    return cost, parent, closed


@inlined
def walked_back(
    parent: npt.NDArray[np.int64], source: int, target: int, width: int
) -> npt.NDArray[np.int64]:
    """The cells from ``source`` to ``target`` by ``parent``, every cell of each straight or
    diagonal line from a cell's parent to it: A*'s steps of one cell, jump point search's jumps
    between its jump points."""
    steps, node = 0, target
    while node != source:
        before = parent[node]
        steps += max(abs(node % width - before % width), abs(node // width - before // width))
        node = before
    path = np.empty((steps + 1, 2), dtype=np.int64)
    path[0, 0], path[0, 1] = source % width, source // width
    i, node = steps, target
    while node != source:
        before = parent[node]
        x, y, bx, by = node % width, node // width, before % width, before // width
        sx, sy = (bx > x) - (bx < x), (by > y) - (by < y)
        while x != bx or y != by:
            path[i, 0], path[i, 1] = x, y
            i, x, y = i - 1, x + sx, y + sy
        node = before
    return path


@compiled("Tuple((int64[:, ::1], int64, int64))(boolean[:, ::1], int64[::1], float64)")
def search_kernel(
    blocked: BoolGrid, ends: npt.NDArray[np.int64], weight: float
) -> tuple[npt.NDArray[np.int64], int, int]:
    """:func:`search` on ``blocked`` from ``ends[:2]`` to ``ends[2:]``: the path's ``(x, y)``
    rows (none if unreachable), nodes expanded, nodes pushed. A heap row is ``f, -g, order,
    node``."""
    height, width = blocked.shape
    gx, gy = ends[2], ends[3]
    cost, parent, closed = scratch(height * width)
    source, target = ends[1] * width + ends[0], gy * width + gx
    cost[source] = 0.0
    heap = heap_push(
        np.empty((1024, 4)), 0, weight * octile(ends[0], ends[1], gx, gy), 0, 0, source
    )
    size, pushed, expanded = 1, 0, 0
    while size > 0:
        g, node = -heap[0, 1], int(heap[0, 3])
        heap_pop(heap, size)
        size -= 1
        if closed[node]:
            continue
        closed[node] = True
        if node == target:
            break
        expanded += 1
        y, x = node // width, node % width
        for k in range(8):  # successors pushed in MOVES' order
            sx, sy = STEPS[k, 0], STEPS[k, 1]
            if not legal_move(blocked, x, y, sx, sy):
                continue
            nx, ny = x + sx, y + sy
            step = SQRT2 if sx != 0 and sy != 0 else 1.0
            near = ny * width + nx
            new = g + step
            if closed[near] or new >= cost[near]:
                continue
            cost[near] = new
            parent[near] = node
            pushed += 1
            f = new + weight * octile(nx, ny, gx, gy)
            heap = heap_push(heap, size, f, -new, pushed, near)
            size += 1
    if not closed[target]:
        return np.empty((0, 2), dtype=np.int64), expanded, pushed
    return walked_back(parent, source, target, width), expanded, pushed
