"""Fleets from seeds: vehicles over a forest at a constant density, for any number of them.

Each vehicle flies 30-50 m between a start and a goal drawn at random in a square forest whose
side grows with the square root of the fleet (``AREA_PER_VEHICLE_M2`` each), so what one vehicle
meets (neighbours, trees, distance) stays the same as the fleet grows: the scale benchmark's
fleets, and the shipped ``forest-50``.
"""

from __future__ import annotations

import math

import numpy as np

from sim.scenario import FleetScenario

AREA_PER_VEHICLE_M2 = 400.0
AREA_PER_TREE_M2 = 120.0
TRIP_M = (30.0, 50.0)
RADIUS_M = 0.4
SPEED_MPS = 2.5
CLEAR_M = 3.0
"""Starts and goals at least this far from each other (centre to centre) and from any tree's
surface."""


def over_forest(vehicles: int, seed: int) -> FleetScenario:
    """``vehicles`` vehicles crossing a random forest, at a constant density."""
    rng = np.random.default_rng(seed)
    side = math.sqrt(vehicles * AREA_PER_VEHICLE_M2)
    trees: list[tuple[float, float, float]] = []
    while len(trees) < round(side * side / AREA_PER_TREE_M2):
        n, e, r = rng.uniform(0.0, side), rng.uniform(0.0, side), rng.uniform(0.3, 0.8)
        trees.append((round(float(n), 2), round(float(e), 2), round(float(r), 2)))
    ends: list[tuple[float, float]] = []

    def free(p: tuple[float, float]) -> bool:
        return all(math.dist(p, q) >= CLEAR_M for q in ends) and all(
            math.dist(p, (n, e)) - r >= CLEAR_M for n, e, r in trees
        )

    members: list[dict[str, object]] = []
    while len(members) < vehicles:
        start = (round(float(rng.uniform(0, side)), 2), round(float(rng.uniform(0, side)), 2))
        trip, heading = rng.uniform(*TRIP_M), rng.uniform(0, 2 * math.pi)
        goal = (
            round(start[0] + float(trip * math.cos(heading)), 2),
            round(start[1] + float(trip * math.sin(heading)), 2),
        )
        inside = all(0 <= v <= side for v in goal)
        if inside and free(start) and free(goal) and math.dist(start, goal) >= CLEAR_M:
            ends += [start, goal]
            members.append({"id": f"v{len(members):03d}", "start": start, "goal": goal})
    return FleetScenario.model_validate(
        {
            "name": f"forest-{vehicles}-s{seed}",
            "time_limit_s": round(30 + 3 * TRIP_M[1] / SPEED_MPS),
            "vehicle": {"altitude_m": 5.0, "radius_m": RADIUS_M, "max_speed_mps": SPEED_MPS},
            "vehicles": members,
            "obstacles": [{"kind": "cylinder", "center": [n, e], "radius": r} for n, e, r in trees],
        }
    )
