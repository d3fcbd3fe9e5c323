"""Dijkstra: uniform-cost search, optimal, no heuristic (A* with ``h = 0``)."""

from __future__ import annotations

from companion.config import PlannerConfig
from companion.grid import Cell, Grid
from companion.planners.best_first import search, zero
from companion.planners.interface import PlanResult

NAME = "dijkstra"


def plan(grid: Grid, start: Cell, goal: Cell, config: PlannerConfig | None = None) -> PlanResult:
    """Shortest path by Dijkstra (the config has nothing for it)."""
    return search(grid, start, goal, NAME, zero)
