"""The full plan against the references (issue 19), in one run, on the same maps.

For each map: the potential field's whole plan (connectivity check, field, descent with escapes:
``descent.plan``, as the navigator calls it), our A* (``search.astar``, no corner cutting, octile
costs), our jump point search (``jump_points.jump_point_search``: A* with the same rules, the
same optimum, successors only where a path may turn) and pyastar2d (C++ A*, the reference
extra), each timed in turn so the machine's noise falls on all four; medians of ``--repeats``
runs and the ratio to pyastar2d. pyastar2d's rules
are not ours: a diagonal costs as much as a straight step and may pass between two blocked
cells that touch at a corner; each line says how many corners its path cut and its length (by
our costs) against the optimum under ours, so a ratio is read knowing what the reference
skipped. Maps: random cell-aligned squares of side 1 to N/25 (start and goal near opposite
corners, as ``field_speed.py``) and the study's seeded random maps (``companion bench``'s). Run:
``python benchmarks/plan_speed.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Iterator
from itertools import pairwise

import numpy as np
from field_speed import free_pair, squares

from companion.core import descent, search
from companion.core.grid import Cell, Grid, legal_move
from companion.core.jump_points import jump_point_search
from companion.core.potential import add_square
from companion.study.references import pyastar2d_plan
from companion.study.sweep import random_problem

Problem = tuple[str, Grid, Cell, Cell]


def problems() -> Iterator[Problem]:
    rng = np.random.default_rng(2026)
    for n in (200, 400, 800):
        for k in (50, 400):
            occupied = np.zeros((n, n), dtype=np.bool_)
            for centre, side in squares(n, k, rng):
                add_square(occupied, centre, side)
            grid = Grid(occupied)
            yield (f"squares-{n}-k{k}", grid, *free_pair(grid, rng))
    for side in (256, 512):
        for density in (0.1, 0.25):
            p = random_problem(side, density, 0)
            yield (p.name, p.grid, p.start, p.goal)


def timed(plan: Callable[[Grid, Cell, Cell], object], grid: Grid, start: Cell, goal: Cell) -> float:
    began = time.perf_counter()
    plan(grid, start, goal)
    return (time.perf_counter() - began) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="runs per median (default 7)")
    args = parser.parse_args()
    print(
        f"{'map':<22} {'apf ms':>8} {'astar ms':>9} {'jps ms':>7} {'pyastar2d ms':>13}  ratios to "
        "pyastar2d; "
        "the corners its path cuts, its length against the optimum"
    )
    planners = {
        "apf": descent.plan,
        "astar": search.astar,
        "jps": jump_point_search,
        "pyastar2d": pyastar2d_plan,
    }
    for name, grid, start, goal in problems():
        # the first call of each pays for nothing the others do not
        first = {p: plan(grid, start, goal) for p, plan in planners.items()}
        optimum, reference = first["astar"], first["pyastar2d"]
        cuts = sum(
            not legal_move(grid.blocked, x, y, nx - x, ny - y)
            for (x, y), (nx, ny) in pairwise(reference.path)
        )
        times: dict[str, list[float]] = {p: [] for p in planners}
        for _ in range(args.repeats):
            for p, plan in planners.items():
                times[p].append(timed(plan, grid, start, goal))
        apf, astar, jps, ref = (statistics.median(times[p]) for p in planners)
        print(
            f"{name:<22} {apf:>8.2f} {astar:>9.2f} {jps:>7.2f} {ref:>13.2f}  "
            f"apf/ref {apf / ref:.2f}x astar/ref {astar / ref:.2f}x jps/ref {jps / ref:.2f}x; "
            f"{cuts} corners, {reference.length / optimum.length:.3f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
