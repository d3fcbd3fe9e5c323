"""Best-first search on the grid graph (binary heap), shared by A* and Dijkstra.

Expands nodes in order of ``f = g + h`` (Hart, Nilsson & Raphael 1968); with ``h = 0`` it is
Dijkstra (1959). Ties on ``f`` go to the larger ``g`` (deeper first), then to insertion order,
so the result is deterministic. Both are optimal with a consistent heuristic.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable

from companion.core.grid import MOVES, STEP_COSTS, Cell, Grid, move_masks
from companion.core.planning import PlanResult, check_endpoints

Heuristic = Callable[[int, int, int, int], float]
"""``h(x, y, goal_x, goal_y)`` in cells."""

SQRT2_MINUS_2 = math.sqrt(2.0) - 2.0


def octile(x: int, y: int, gx: int, gy: int) -> float:
    """Exact cost in free space with 8 moves: ``max + (sqrt 2 - 1) min`` of ``|dx|, |dy|``."""
    dx, dy = abs(x - gx), abs(y - gy)
    return dx + dy + SQRT2_MINUS_2 * min(dx, dy)


def zero(x: int, y: int, gx: int, gy: int) -> float:
    """No heuristic: Dijkstra."""
    return 0.0


def search(grid: Grid, start: Cell, goal: Cell, name: str, heuristic: Heuristic) -> PlanResult:
    """Shortest 8-connected path without corner cutting, or ``unreachable``."""
    check_endpoints(grid, start, goal)
    width = grid.width
    masks = move_masks(grid.blocked).ravel().tolist()
    offsets = [dy * width + dx for dx, dy in MOVES]
    moves = list(zip(range(8), offsets, STEP_COSTS, strict=True))
    gx, gy = goal
    source, target = start[1] * width + start[0], goal[1] * width + goal[0]
    cost = {source: 0.0}
    parent = {source: -1}
    closed = bytearray(grid.cells)
    heap = [(heuristic(start[0], start[1], gx, gy), 0.0, 0, source)]
    pushed = expanded = 0
    while heap:
        _, neg_g, _, node = heapq.heappop(heap)
        if closed[node]:
            continue
        closed[node] = 1
        if node == target:
            break
        expanded += 1
        g = -neg_g
        mask = masks[node]
        for bit, offset, step in moves:
            if not mask >> bit & 1:
                continue
            nxt = node + offset
            new = g + step
            if closed[nxt] or new >= cost.get(nxt, math.inf):
                continue
            cost[nxt] = new
            parent[nxt] = node
            pushed += 1
            y, x = divmod(nxt, width)
            heapq.heappush(heap, (new + heuristic(x, y, gx, gy), -new, pushed, nxt))
    stats = {"nodes_expanded": expanded, "nodes_pushed": pushed}
    if not closed[target]:
        detail = "no path joins start and goal (the search exhausted the reachable cells)"
        return PlanResult(name, False, (start,), "unreachable", detail, stats=stats)
    path = []
    node = target
    while node != -1:
        y, x = divmod(node, width)
        path.append((x, y))
        node = parent[node]
    return PlanResult(name, True, tuple(reversed(path)), stats=stats)


def astar(grid: Grid, start: Cell, goal: Cell) -> PlanResult:
    """A*: optimal with the octile heuristic, consistent for 8 moves costing 1 and sqrt 2."""
    return search(grid, start, goal, "astar", octile)
