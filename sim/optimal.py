"""The reference for a flown path: the shortest path on the true world at the planning resolution.

The world is sampled at cell centres ``resolution`` apart; a cell is blocked where its centre is
closer than the vehicle's radius to an obstacle (the configuration space), at the world's time 0.
A* with octile moves and no corner cutting finds the shortest cell path. Its length is an upper
bound on the any-angle optimum by at most 8 % (octile against Euclidean), so a smooth flight can
come in slightly under it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from companion.core.grid import Grid
from companion.study.planners import astar
from sim.world import World

MARGIN_M = 10.0
"""Free space kept around start, goal and obstacles, so detours round the outside count."""

Point = tuple[float, float]


class Reference:
    """The true world's configuration space at the planning resolution, sampled once for every
    start and goal in ``ends``: a fleet's vehicles share one (one grid per vehicle took 10 s
    each over a forest of 330 trees)."""

    def __init__(
        self, world: World, ends: Sequence[Point], radius_m: float, resolution_m: float
    ) -> None:
        points = [*ends, *(shape.center_at(0.0) for shape in world.shapes)]
        if world.cells is not None:
            h, w = world.cells.blocked.shape
            points += [(0.0, 0.0), (h * world.cells.resolution, w * world.cells.resolution)]
        self._low = np.min(points, axis=0) - MARGIN_M
        high = np.max(points, axis=0) + MARGIN_M
        self._resolution = resolution_m
        rows, cols = (math.ceil(v) for v in (high - self._low) / resolution_m)
        north = self._low[0] + (np.arange(rows) + 0.5) * resolution_m
        east = self._low[1] + (np.arange(cols) + 0.5) * resolution_m
        blocked = world.nearer_than(north, east, radius_m)
        for x, y in map(self._cell, ends):  # the scenario guarantees clearance there
            blocked[y, x] = False
        self._grid = Grid(blocked)

    def _cell(self, p: Point) -> tuple[int, int]:
        return int((p[1] - self._low[1]) // self._resolution), int(
            (p[0] - self._low[0]) // self._resolution
        )

    def length(self, start: Point, goal: Point) -> float | None:
        """Metres along the shortest collision-free cell path, or None when unreachable."""
        result = astar.plan(self._grid, self._cell(start), self._cell(goal))
        return result.length * self._resolution if result.reached else None


def optimal_length(
    world: World, start: Point, goal: Point, radius_m: float, resolution_m: float
) -> float | None:
    """Metres along the shortest collision-free cell path, or None when the goal is unreachable."""
    return Reference(world, (start, goal), radius_m, resolution_m).length(start, goal)
