"""Grid planners behind one interface: ``plan(grid, start, goal, config) -> PlanResult``.

All use the same 8-connected moves without corner cutting and return the same result type.
"""

from __future__ import annotations

from collections.abc import Callable

from companion.core.grid import Cell, Grid
from companion.core.planning import PlanResult
from companion.study.config import StudyConfig
from companion.study.planners import apf, astar, dijkstra, dp, floyd, ga, jps

Planner = Callable[[Grid, Cell, Cell, StudyConfig], PlanResult]

PLANNERS: dict[str, Planner] = {
    module.NAME: module.plan for module in (apf, astar, jps, dijkstra, floyd, dp, ga)
}
