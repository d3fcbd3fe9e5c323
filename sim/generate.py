"""Random scenarios from seeds: forests of trees, and mazes cut from Moving AI benchmark maps.

A seed fixes everything (the same seed, the same scenario), so a failure found by the suite can
be flown again by name. Seeds alternate: even seeds are forests, odd seeds are map flights.
A map flight takes a row of the map's ``.scen`` file whose optimal length is 8 to 20 cells and
flies it at 2 m a cell.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from companion.study.movingai import SCHEME, benchmark_folder, parse_scenarios
from sim.scenario import Scenario
from sim.world import Cylinder, World

MAPS = ("maze-32-32-2", "room-32-32-4", "random-32-32-20", "room-64-64-8", "random-64-64-20")
MAP_RESOLUTION_M = 2.0
FOREST_TREES = (20, 45)
FOREST_LENGTH_M = 40.0
FOREST_WIDTH_M = 24.0
RADIUS_M = 0.3
SPEED_MPS = 2.0


def _timed(name: str, straight_m: float, vehicle: dict[str, object], **rest: object) -> Scenario:
    """A scenario with time for three times the straight distance, plus start-up."""
    return Scenario.model_validate(
        {"name": name, "time_limit_s": round(30 + 3 * straight_m / SPEED_MPS), "vehicle": vehicle}
        | rest
    )


def forest(seed: int) -> Scenario:
    """Trees of 0.3 to 1 m radius between a start and a goal 40 m apart."""
    rng = np.random.default_rng(seed)
    start, goal = (0.0, 0.0), (FOREST_LENGTH_M, 0.0)
    trees: list[dict[str, object]] = []
    keep_clear = World((Cylinder(start, 2.0), Cylinder(goal, 2.0)))
    while len(trees) < rng.integers(*FOREST_TREES):
        n = float(rng.uniform(4.0, FOREST_LENGTH_M - 4.0))
        e = float(rng.uniform(-FOREST_WIDTH_M / 2, FOREST_WIDTH_M / 2))
        r = float(rng.uniform(0.3, 1.0))
        if keep_clear.clearance((n, e), 0.0) > r:
            trees.append(
                {"kind": "cylinder", "center": [round(n, 2), round(e, 2)], "radius": round(r, 2)}
            )
    vehicle = {"start": start, "altitude_m": 5.0, "radius_m": RADIUS_M, "max_speed_mps": SPEED_MPS}
    return _timed(
        f"forest-s{seed}",
        FOREST_LENGTH_M,
        vehicle,
        goal={"position": goal},
        obstacles=trees,
        sensor={"seed": seed},
    )


def maze(seed: int, folder: Path | None = None) -> Scenario:
    """A flight across a Moving AI map, start and goal from its ``.scen`` file; the maps are the
    package's (:func:`benchmark_folder`) unless ``folder`` is given."""
    rng = np.random.default_rng(seed)
    name = MAPS[int(rng.integers(len(MAPS)))]
    maps = folder or benchmark_folder()
    rows = [
        s for s in parse_scenarios(maps / f"{name}-random-1.scen") if 8 <= s.optimal_length <= 20
    ]
    row = rows[int(rng.integers(len(rows)))]

    def at(cell: tuple[int, int]) -> tuple[float, float]:
        x, y = cell
        return ((y + 0.5) * MAP_RESOLUTION_M, (x + 0.5) * MAP_RESOLUTION_M)

    start, goal = at(row.start), at(row.goal)
    vehicle = {"start": start, "altitude_m": 5.0, "radius_m": RADIUS_M, "max_speed_mps": SPEED_MPS}
    return _timed(
        f"{name}-s{seed}",
        row.optimal_length * MAP_RESOLUTION_M,
        vehicle,
        goal={"position": goal},
        world={
            "map": str(folder / f"{name}.map") if folder else f"{SCHEME}{name}.map",
            "resolution_m": MAP_RESOLUTION_M,
        },
        sensor={"range_m": 10.0, "max_points": 300, "seed": seed},
    )


def generated(seed: int, folder: Path | None = None) -> Scenario:
    """Scenario number ``seed`` of the random suite."""
    return forest(seed) if seed % 2 == 0 else maze(seed, folder)
