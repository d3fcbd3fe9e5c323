"""Dynamic programming: value iteration of the Bellman equation, then greedy descent.

``V(goal) = 0``, ``V(s) = min_a [c(s, a) + V(s')]`` over the 8 legal moves (Bellman 1957), swept
over the whole grid at once (numpy, one shifted array per move) until no value changes; then
the vehicle steps to the neighbour minimising ``c + V``. ``V`` is the exact cost-to-go, so it is
itself a potential field without local minima (a navigation function): every free cell that can
reach the goal has a neighbour strictly lower, and the descent is the optimal path.
"""

from __future__ import annotations

import numpy as np

from companion.core.grid import MOVES, STEP_COSTS, Cell, Grid, move_masks
from companion.core.planning import PlanResult, Values, check_endpoints
from companion.study.config import StudyConfig

NAME = "dp"


def cost_to_go(grid: Grid, goal: Cell) -> tuple[np.ndarray, int]:
    """The converged value function (inf where the goal cannot be reached) and the sweeps run.

    Each sweep is a Jacobi update from the previous values; it converges in at most as many
    sweeps as the longest optimal path has steps, plus one to confirm.
    """
    height, width = grid.blocked.shape
    masks = move_masks(grid.blocked)
    costs = [np.where((masks >> bit) & 1 == 1, step, np.inf) for bit, step in enumerate(STEP_COSTS)]
    value = np.full((height + 2, width + 2), np.inf)  # an unreachable border of one cell
    value[1 + goal[1], 1 + goal[0]] = 0.0
    inner = value[1:-1, 1:-1]
    candidate = np.empty((height, width))
    sweeps = 0
    while True:
        sweeps += 1
        best = inner.copy()
        for (dx, dy), cost in zip(MOVES, costs, strict=True):  # cost is inf for illegal moves
            np.add(value[1 + dy : 1 + dy + height, 1 + dx : 1 + dx + width], cost, out=candidate)
            np.minimum(best, candidate, out=best)
        if np.array_equal(best, inner):
            return best, sweeps
        inner[...] = best


def plan(grid: Grid, start: Cell, goal: Cell, config: StudyConfig | None = None) -> PlanResult:
    """Optimal path by descending the exact cost-to-go."""
    check_endpoints(grid, start, goal)
    value, sweeps = cost_to_go(grid, goal)
    stats = {"nodes_expanded": sweeps * int((~grid.blocked).sum()), "sweeps": sweeps}
    if not np.isfinite(value[start[1], start[0]]):
        return PlanResult(
            NAME,
            False,
            (start,),
            "unreachable",
            "no path joins start and goal",
            stats=stats,
            field=Values(value),
        )
    path = [start]
    cell = start
    while cell != goal:
        cell = min(grid.neighbours(cell), key=lambda n: n[1] + value[n[0][1], n[0][0]])[0]
        path.append(cell)
    return PlanResult(NAME, True, tuple(path), stats=stats, field=Values(value))
