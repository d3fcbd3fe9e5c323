"""A*: optimal with the octile heuristic, which is consistent for 8 moves costing 1 and sqrt 2."""

from __future__ import annotations

from companion.config import PlannerConfig
from companion.grid import Cell, Grid
from companion.planners.best_first import octile, search
from companion.planners.interface import PlanResult

NAME = "astar"


def plan(grid: Grid, start: Cell, goal: Cell, config: PlannerConfig | None = None) -> PlanResult:
    """Shortest path by A* (the config has nothing for it)."""
    return search(grid, start, goal, NAME, octile)
