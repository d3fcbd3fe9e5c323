"""Field and plan speed on random square-obstacle grids (issue: foundation and planner).

Times, in the same run: the vectorised field (one taxicab distance transform), the textbook
per-cell Python loop over obstacles (on 400 x 400 a sample of rows, scaled), and the full plan
(field + descent with escapes). Prints medians and ratios. Run: ``make bench`` or
``python benchmarks/field_speed.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable

import numpy as np

from companion.core.grid import Grid, connected
from companion.core.potential import FieldConfig, PotentialField, add_square
from companion.study.config import StudyConfig
from companion.study.planners import apf

CONFIG = FieldConfig()
SIZES = (100, 200, 400)
COUNTS = (10, 50, 200)


def squares(n: int, k: int, rng: np.random.Generator) -> list[tuple[tuple[float, float], int]]:
    """``k`` cell-aligned squares with sides 1..n/25 anywhere on an ``n x n`` grid."""
    out = []
    for _ in range(k):
        side = int(rng.integers(1, max(2, n // 25) + 1))
        x, y = rng.integers(0, n - side + 1, size=2)
        out.append(((x + side / 2, y + side / 2), side))
    return out


def vectorised_field(
    n: int, obstacles: list[tuple[tuple[float, float], int]], goal: tuple[int, int]
) -> PotentialField:
    occupied = np.zeros((n, n), dtype=np.bool_)
    for centre, side in obstacles:
        add_square(occupied, centre, side)
    return PotentialField.build(occupied, goal, CONFIG)


def loop_field_rows(
    n: int, obstacles: list[tuple[tuple[float, float], int]], goal: tuple[int, int], rows: int
) -> list[list[float]]:
    """The textbook way: for every cell, the paper's g and p for every obstacle, then the max."""
    out = []
    for y in range(rows):
        row = []
        for x in range(n):
            best = 0.0
            for (x0, y0), side in obstacles:
                h = side / 2
                g = 0.0
                for t in (x0 - h - x, x - x0 - h + 1, y0 - h - y, y - y0 - h + 1):
                    g += t + abs(t)
                best = max(best, CONFIG.p_max / (1 + g))
            row.append(best + CONFIG.attraction_gain * math.hypot(x - goal[0], y - goal[1]))
        out.append(row)
    return out


def median_ms(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        fn()
        times.append((time.perf_counter() - began) * 1e3)
    return statistics.median(times)


def free_pair(grid: Grid, rng: np.random.Generator) -> tuple[tuple[int, int], tuple[int, int]]:
    """Start near one corner, goal near the other, both free and connected."""
    n = grid.width
    while True:
        sx, sy = rng.integers(0, n // 8, size=2)
        gx, gy = n - 1 - rng.integers(0, n // 8, size=2)
        start, goal = (int(sx), int(sy)), (int(gx), int(gy))
        if grid.is_free(start) and grid.is_free(goal) and connected(grid.blocked, start, goal):
            return start, goal


def measure(n: int, k: int, rng: np.random.Generator, repeats: int) -> str:
    """One table row: field, loop and plan times for ``k`` squares on an ``n x n`` grid."""
    obstacles = squares(n, k, rng)
    grid = Grid(vectorised_field(n, obstacles, (0, 0)).distance == 0)
    start, goal = free_pair(grid, rng)
    field_ms = median_ms(lambda: vectorised_field(n, obstacles, goal), repeats)
    rows = n if n <= 100 else 8
    loop_ms = median_ms(lambda: loop_field_rows(n, obstacles, goal, rows), 3) * n / rows
    config = StudyConfig()
    plan_ms = median_ms(lambda: apf.plan(grid, start, goal, config), repeats)
    escapes = len(apf.plan(grid, start, goal, config).virtual_obstacles)
    sampled = "" if rows == n else f" (from {rows} rows)"
    return (
        f"{n:>4} x {n:<3} {k:>4} {field_ms:>9.2f} {loop_ms:>10.0f} "
        f"{loop_ms / field_ms:>10.0f}x {plan_ms:>8.2f} {escapes:>8}{sampled}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="runs per median (default 9)")
    args = parser.parse_args()
    rng = np.random.default_rng(2026)
    print(
        f"{'grid':>9} {'K':>4} {'field ms':>9} {'loop ms':>10} {'loop/field':>11} "
        f"{'plan ms':>8} {'escapes':>8}"
    )
    for n in SIZES:
        for k in COUNTS:
            print(measure(n, k, rng, args.repeats), flush=True)


if __name__ == "__main__":
    main()
