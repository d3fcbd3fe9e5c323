"""Grid planners behind one interface: ``plan(grid, start, goal, config) -> PlanResult``."""

from __future__ import annotations

from collections.abc import Callable

from companion.config import PlannerConfig
from companion.grid import Cell, Grid
from companion.planners import apf
from companion.planners.interface import PlanResult

Planner = Callable[[Grid, Cell, Cell, PlannerConfig], PlanResult]

PLANNERS: dict[str, Planner] = {
    apf.NAME: apf.plan,
}
