"""A* in the study: the core's search (``companion/core/search.py``) with the octile heuristic."""

from __future__ import annotations

from companion.core import search
from companion.core.grid import Cell, Grid
from companion.core.planning import PlanResult
from companion.study.config import StudyConfig

NAME = "astar"


def plan(grid: Grid, start: Cell, goal: Cell, config: StudyConfig | None = None) -> PlanResult:
    """Shortest path by A* (the config has nothing for it)."""
    return search.astar(grid, start, goal)
