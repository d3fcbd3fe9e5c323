"""Jump point search in the study: A*'s search with only the cells where an optimal path may turn
as successors (``companion/core/jump_points.py``)."""

from __future__ import annotations

from companion.core import jump_points
from companion.core.grid import Cell, Grid
from companion.core.planning import PlanResult
from companion.study.config import StudyConfig

NAME = jump_points.NAME


def plan(grid: Grid, start: Cell, goal: Cell, config: StudyConfig | None = None) -> PlanResult:
    """Shortest path by jump point search (the config has nothing for it)."""
    return jump_points.jump_point_search(grid, start, goal)
