"""The reference for a flown path: the shortest path on the true world at the planning resolution.

The world is sampled at cell centres ``resolution`` apart; a cell is blocked where its centre is
closer than the vehicle's radius to an obstacle (the configuration space), at the world's time 0.
A* with octile moves and no corner cutting finds the shortest cell path. Its length is an upper
bound on the any-angle optimum by at most 8 % (octile against Euclidean), so a smooth flight can
come in slightly under it.
"""

from __future__ import annotations

import math

import numpy as np

from companion.core.grid import Grid
from companion.study.planners import astar
from sim.world import World

MARGIN_M = 10.0
"""Free space kept around start, goal and obstacles, so detours round the outside count."""


def optimal_length(
    world: World,
    start: tuple[float, float],
    goal: tuple[float, float],
    radius_m: float,
    resolution_m: float,
) -> float | None:
    """Metres along the shortest collision-free cell path, or None when the goal is unreachable."""
    points = [start, goal, *(shape.center_at(0.0) for shape in world.shapes)]
    if world.cells is not None:
        h, w = world.cells.blocked.shape
        points += [(0.0, 0.0), (h * world.cells.resolution, w * world.cells.resolution)]
    low = np.min(points, axis=0) - MARGIN_M
    high = np.max(points, axis=0) + MARGIN_M
    rows, cols = (math.ceil(v) for v in (high - low) / resolution_m)
    north = low[0] + (np.arange(rows) + 0.5) * resolution_m
    east = low[1] + (np.arange(cols) + 0.5) * resolution_m
    centres = np.stack(np.meshgrid(north, east, indexing="ij"), axis=-1)
    blocked = world.clearances(centres, 0.0) < radius_m

    def cell(p: tuple[float, float]) -> tuple[int, int]:
        return int((p[1] - low[1]) // resolution_m), int((p[0] - low[0]) // resolution_m)

    a, b = cell(start), cell(goal)
    for x, y in (a, b):  # the scenario guarantees clearance there; sampling may not show it
        blocked[y, x] = False
    result = astar.plan(Grid(blocked), a, b)
    return result.length * resolution_m if result.reached else None
