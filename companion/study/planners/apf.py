"""The paper's potential field in the study: the core's descent (``companion/core/descent.py``)."""

from __future__ import annotations

from companion.core import descent
from companion.core.grid import Cell, Grid
from companion.core.planning import PlanResult
from companion.study.config import StudyConfig

NAME = descent.NAME


def plan(grid: Grid, start: Cell, goal: Cell, config: StudyConfig | None = None) -> PlanResult:
    """Descend the field with virtual-obstacle escapes, as the navigator does."""
    return descent.plan(grid, start, goal, config)
