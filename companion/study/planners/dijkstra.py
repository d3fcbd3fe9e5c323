"""Dijkstra: uniform-cost search, optimal, no heuristic (A* with ``h = 0``)."""

from __future__ import annotations

from companion.core.grid import Cell, Grid
from companion.core.planning import PlanResult
from companion.core.search import search
from companion.study.config import StudyConfig

NAME = "dijkstra"


def plan(grid: Grid, start: Cell, goal: Cell, config: StudyConfig | None = None) -> PlanResult:
    """Shortest path by Dijkstra (the config has nothing for it)."""
    return search(grid, start, goal, NAME, 0.0)
