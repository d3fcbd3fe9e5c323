"""Planners a user would otherwise pick, run beside ours when installed (the ``reference`` extra).

- ``pyastar2d``: a C++ A* (with ``allow_diagonal``). It charges a diagonal step like a straight
  one and lets diagonals cut blocked corners, so it solves a looser problem: its time is a speed
  reference, its length (measured with our step costs) may come out below our optimum.
- ``networkx``: ``astar_path`` on the same grid graph as ours (no corner cutting, sqrt 2
  diagonals, octile heuristic); the time includes building the graph, as a user would have to.
"""

from __future__ import annotations

import importlib.util

import numpy as np

from companion.core.grid import MOVES, STEP_COSTS, Cell, Grid, cells_of, move_masks
from companion.core.planning import PlanResult, check_endpoints
from companion.core.search import octile
from companion.study.config import StudyConfig
from companion.study.planners import Planner


def pyastar2d_plan(
    grid: Grid, start: Cell, goal: Cell, config: StudyConfig | None = None
) -> PlanResult:
    import pyastar2d

    check_endpoints(grid, start, goal)
    weights = np.where(grid.blocked, np.inf, 1.0).astype(np.float32)
    rows = pyastar2d.astar_path(weights, start[::-1], goal[::-1], allow_diagonal=True)
    if rows is None:
        return PlanResult("pyastar2d", False, (start,), "unreachable", "no path found")
    return PlanResult("pyastar2d", True, cells_of(rows[:, ::-1]))


def networkx_plan(
    grid: Grid, start: Cell, goal: Cell, config: StudyConfig | None = None
) -> PlanResult:
    import networkx as nx

    check_endpoints(grid, start, goal)
    masks = move_masks(grid.blocked)
    graph = nx.DiGraph()
    for bit, ((dx, dy), step) in enumerate(zip(MOVES, STEP_COSTS, strict=True)):
        ys, xs = np.nonzero((masks >> bit) & 1)
        graph.add_weighted_edges_from(
            ((x, y), (x + dx, y + dy), step) for x, y in zip(xs.tolist(), ys.tolist(), strict=True)
        )
    try:
        path = nx.astar_path(
            graph, start, goal, heuristic=lambda a, b: octile(a[0], a[1], b[0], b[1])
        )
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return PlanResult("networkx", False, (start,), "unreachable", "no path found")
    return PlanResult("networkx", True, tuple(path))


def available() -> dict[str, Planner]:
    """The reference planners whose packages are installed."""
    found: dict[str, Planner] = {}
    if importlib.util.find_spec("pyastar2d"):
        found["pyastar2d"] = pyastar2d_plan
    if importlib.util.find_spec("networkx"):
        found["networkx"] = networkx_plan
    return found
