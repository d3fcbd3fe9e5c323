"""Floyd-Warshall: all-pairs shortest paths on the grid graph, then the one pair asked for.

``d_ij = min(d_ij, d_ik + d_kj)`` for every intermediate ``k`` (Floyd 1962), run by scipy's
compiled ``csgraph.floyd_warshall`` on the free cells. Time grows as ``n^3`` and memory as ``n^2``
in the free cells ``n``, so grids above ``[floyd] max_cells`` are refused up front.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import floyd_warshall

from companion.core.grid import MOVES, STEP_COSTS, Cell, Grid, move_masks
from companion.core.planning import PlanResult, check_endpoints
from companion.errors import GridTooLargeError
from companion.study.config import StudyConfig

NAME = "floyd"


def plan(grid: Grid, start: Cell, goal: Cell, config: StudyConfig | None = None) -> PlanResult:
    """Shortest path from the all-pairs distance and predecessor matrices."""
    limit = (config or StudyConfig()).floyd.max_cells
    if grid.cells > limit:
        raise GridTooLargeError(
            f"floyd refuses the {grid.width} x {grid.height} grid: {grid.cells} cells is above "
            f"the limit of {limit} ([floyd] max_cells); Floyd-Warshall's time grows as cells^3"
        )
    check_endpoints(grid, start, goal)
    free = ~grid.blocked
    index = np.full(grid.blocked.shape, -1, dtype=np.int64)
    index[free] = np.arange(int(free.sum()))
    masks = move_masks(grid.blocked)
    ys, xs = np.nonzero(free)
    sources, targets, weights = [], [], []
    for bit, ((dx, dy), step) in enumerate(zip(MOVES, STEP_COSTS, strict=True)):
        legal = (masks[ys, xs] >> bit) & 1 == 1
        sources.append(index[ys[legal], xs[legal]])
        targets.append(index[ys[legal] + dy, xs[legal] + dx])
        weights.append(np.full(int(legal.sum()), step))
    n = len(ys)
    graph = csr_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))),
        shape=(n, n),
    )
    _, predecessors = floyd_warshall(graph, directed=True, return_predecessors=True)
    stats = {"nodes_expanded": n, "edges": graph.nnz}
    s, g = int(index[start[1], start[0]]), int(index[goal[1], goal[0]])
    if s != g and predecessors[s, g] < 0:
        return PlanResult(
            NAME, False, (start,), "unreachable", "no path joins start and goal", stats=stats
        )
    path = [goal]
    node = g
    while node != s:
        node = int(predecessors[s, node])
        path.append((int(xs[node]), int(ys[node])))
    return PlanResult(NAME, True, tuple(reversed(path)), stats=stats)
