"""Grid planners behind one interface: ``plan(grid, start, goal, config) -> PlanResult``.

All use the same 8-connected moves without corner cutting and return the same result type.
"""

from __future__ import annotations

from collections.abc import Callable

from companion.config import PlannerConfig
from companion.grid import Cell, Grid
from companion.planners import apf, astar, dijkstra, dp, floyd, ga
from companion.planners.interface import PlanResult

Planner = Callable[[Grid, Cell, Cell, PlannerConfig], PlanResult]

PLANNERS: dict[str, Planner] = {
    module.NAME: module.plan for module in (apf, astar, dijkstra, floyd, dp, ga)
}
