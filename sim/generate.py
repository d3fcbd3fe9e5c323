"""Random scenarios from seeds: forests, Moving AI mazes and rooms, traps, corridors, crossers.

A seed fixes everything (the same seed, the same scenario), so a failure found by the suite can
be flown again by name. The seed's remainder by five picks the kind: 0 a forest, 1 a flight
across a Moving AI map (a row of its ``.scen`` file whose optimal length is 8 to 20 cells, at
2 m a cell), 2 a U-shaped trap across the way, 3 walls with a narrow gap, 4 an obstacle crossing
the way at walking speed among a few trees.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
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
TAKEOFF_S = 4.5
"""From the start of the world's clock to flying off: arming, take-off, the offboard warm-up."""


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


def box(center: tuple[float, float], size: tuple[float, float]) -> dict[str, object]:
    return {
        "kind": "box",
        "center": [round(center[0], 2), round(center[1], 2)],
        "size": [round(size[0], 2), round(size[1], 2)],
    }


def _vehicle() -> dict[str, object]:
    return {
        "start": (0.0, 0.0),
        "altitude_m": 5.0,
        "radius_m": RADIUS_M,
        "max_speed_mps": SPEED_MPS,
    }


def trap(seed: int) -> Scenario:
    """A U across the way to a goal 30 to 45 m ahead, open towards the start (the paper's local
    minimum), 8 to 16 m wide with arms 4 to 10 m long, off the line by up to 3 m."""
    rng = np.random.default_rng(seed)
    length = float(rng.uniform(30.0, 45.0))
    width, arms = float(rng.uniform(8.0, 16.0)), float(rng.uniform(4.0, 10.0))
    base_n, offset = length / 2 + arms / 2, float(rng.uniform(-3.0, 3.0))
    obstacles = [
        box((base_n, offset), (1.0, width)),
        box((base_n - arms / 2, offset - width / 2), (arms, 1.0)),
        box((base_n - arms / 2, offset + width / 2), (arms, 1.0)),
    ]
    return _timed(
        f"trap-s{seed}",
        length,
        _vehicle(),
        goal={"position": (round(length, 2), 0.0)},
        obstacles=obstacles,
        sensor={"seed": seed},
    )


def corridor(seed: int) -> Scenario:
    """One to three walls across the way, each with a gap 2 to 3 m wide somewhere along it."""
    rng = np.random.default_rng(seed)
    walls = int(rng.integers(1, 4))
    length = 12.0 * (walls + 1)
    obstacles = []
    for k in range(walls):
        north, gap = 12.0 * (k + 1), float(rng.uniform(2.0, 3.0))
        centre = float(rng.uniform(-8.0, 8.0))
        low, high = centre - gap / 2, centre + gap / 2
        obstacles += [box((north, (low - 20.0) / 2), (1.0, low + 20.0))]
        obstacles += [box((north, (high + 20.0) / 2), (1.0, 20.0 - high))]
    return _timed(
        f"corridor-s{seed}",
        length,
        _vehicle(),
        goal={"position": (length, 0.0)},
        obstacles=obstacles,
        sensor={"seed": seed},
    )


def crossing(seed: int) -> Scenario:
    """An obstacle of 0.5 to 1.5 m radius crossing the way at 0.5 to 1.5 m/s, timed to meet the
    vehicle near halfway, among three to eight trees."""
    rng = np.random.default_rng(seed)
    length = 30.0
    speed, radius = float(rng.uniform(0.5, 1.5)), float(rng.uniform(0.5, 1.5))
    side = 1.0 if rng.random() < 0.5 else -1.0
    meet_n = float(rng.uniform(12.0, 18.0))
    lead = speed * (TAKEOFF_S + meet_n / SPEED_MPS)  # it reaches the line when the vehicle does
    mover = {
        "kind": "cylinder",
        "center": [round(meet_n, 2), round(side * lead, 2)],
        "radius": round(radius, 2),
        "velocity": [0.0, round(-side * speed, 2)],
    }
    keep_clear = World((Cylinder((0.0, 0.0), 2.0), Cylinder((length, 0.0), 2.0)))
    trees: list[dict[str, object]] = []
    while len(trees) < rng.integers(3, 9):
        n, e = float(rng.uniform(4.0, length - 4.0)), float(rng.uniform(-8.0, 8.0))
        r = float(rng.uniform(0.3, 0.8))
        if keep_clear.clearance((n, e), 0.0) > r:
            trees.append(
                {"kind": "cylinder", "center": [round(n, 2), round(e, 2)], "radius": round(r, 2)}
            )
    return _timed(
        f"crossing-s{seed}",
        length,
        _vehicle(),
        goal={"position": (length, 0.0)},
        obstacles=[mover, *trees],
        sensor={"seed": seed},
    )


def generated(seed: int, folder: Path | None = None) -> Scenario:
    """Scenario number ``seed`` of the random suite."""
    kinds: tuple[Callable[[int], Scenario], ...] = (
        forest,
        functools.partial(maze, folder=folder),
        trap,
        corridor,
        crossing,
    )
    return kinds[seed % len(kinds)](seed)
