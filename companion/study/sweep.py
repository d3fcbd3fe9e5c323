"""The paper's comparative study, measured: every planner on the same maps, side by side.

The sweep runs every planner on seeded random maps (sizes x densities x seeds) and on Moving AI
maps (scenario rows, whose last column is the optimal length), smallest first. Each sample is the
median time of up to ``repeats`` runs (fewer once they pass a second) and the peak memory of one
further run under ``tracemalloc``. A planner is not given a larger grid when its time, scaled
linearly with the cells (a lower bound for every planner here), would exceed ``budget_s`` there;
what was skipped, and why, is recorded. The growth exponent of time
against cell count is the slope of a least-squares line through log(median time) vs log(cells).
"""

from __future__ import annotations

import itertools
import statistics
import time
import tracemalloc
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from companion.core.grid import Cell, Grid, components
from companion.core.planning import PlanResult
from companion.errors import GridTooLargeError
from companion.study.config import StudyConfig
from companion.study.movingai import parse_map, parse_scenarios
from companion.study.planners import PLANNERS, Planner
from companion.study.planners.astar import plan as astar

PAPER_CLAIM = "O(M^D): time grows as cells^2 on a 2-D grid (M nodes, D = 2)"
PAPER_EXPONENT = 2.0


@dataclass(frozen=True)
class Problem:
    """One start-goal query on one map."""

    source: str
    """``random`` or ``movingai``."""
    name: str
    grid: Grid
    start: Cell
    goal: Cell
    optimal: float | None
    density: float
    seed: int


@dataclass(frozen=True)
class Sample:
    """One planner on one problem; the CSV's row."""

    planner: str
    source: str
    map: str
    side: int
    cells: int
    density: float
    seed: int
    time_ms: float
    runs: int
    reached: bool
    length: float
    optimal: float | None
    length_ratio: float | None
    nodes_expanded: int
    peak_kib: float | None
    """Traced on the first problem of each grid size per planner only."""


@dataclass(frozen=True)
class Sweep:
    """What to run."""

    sizes: Sequence[int] = (16, 32, 64, 128, 256, 512)
    densities: Sequence[float] = (0.1, 0.25)
    seeds: int = 3
    movingai: Path | None = None
    movingai_rows: int = 3
    movingai_max_cells: int | None = None
    repeats: int = 3
    budget_s: float = 3.0
    planners: Sequence[str] = tuple(PLANNERS)
    config: StudyConfig = field(default_factory=StudyConfig)


def random_problem(side: int, density: float, seed: int) -> Problem:
    """A seeded random map; start and goal are the largest component's first and last cells."""
    rng = np.random.default_rng([side, round(density * 1000), seed])
    blocked = rng.random((side, side)) < density
    labels = components(blocked)
    largest = int(np.bincount(labels.ravel())[1:].argmax()) + 1
    cells = np.argwhere(labels == largest)
    (sy, sx), (gy, gx) = cells[0], cells[-1]
    grid = Grid(blocked)
    start, goal = (int(sx), int(sy)), (int(gx), int(gy))
    optimal = astar(grid, start, goal).length
    return Problem(
        "random", f"random-{side}-{density:g}-{seed}", grid, start, goal, optimal, density, seed
    )


def movingai_problems(folder: Path, rows: int) -> Iterator[Problem]:
    """``rows`` scenario rows of every map, evenly spread (later rows are longer)."""
    for map_path in sorted(folder.glob("*.map")):
        scen = map_path.with_name(map_path.stem + "-random-1.scen")
        if not scen.is_file():
            continue
        grid = parse_map(map_path)
        density = float(grid.blocked.mean())
        scenarios = parse_scenarios(scen)
        for i in np.linspace(0, len(scenarios) - 1, rows).round().astype(int):
            s = scenarios[int(i)]
            yield Problem(
                "movingai", map_path.stem, grid, s.start, s.goal, s.optimal_length, density, int(i)
            )


def problems(sweep: Sweep) -> list[Problem]:
    """Every problem of the sweep, smallest grid first."""
    out = [
        random_problem(side, density, seed)
        for side in sweep.sizes
        for density in sweep.densities
        for seed in range(sweep.seeds)
    ]
    if sweep.movingai is not None:
        limit = sweep.movingai_max_cells
        out += [
            p
            for p in movingai_problems(sweep.movingai, sweep.movingai_rows)
            if limit is None or p.grid.cells <= limit
        ]
    return sorted(out, key=lambda p: p.grid.cells)


def measure(
    planner: Planner, problem: Problem, sweep: Sweep, trace: bool
) -> tuple[PlanResult, list[float], float | None]:
    """The result, the run times in ms, and (if ``trace``) the peak memory of one more run in KiB.

    tracemalloc slows Python code severalfold, so memory is traced in its own run, and only on
    the first problem of each grid size per planner (``trace``)."""
    times: list[float] = []
    result = None
    while len(times) < sweep.repeats and sum(times) < 1000.0:
        began = time.perf_counter()
        result = planner(problem.grid, problem.start, problem.goal, sweep.config)
        times.append((time.perf_counter() - began) * 1e3)
    assert result is not None
    if not trace:
        return result, times, None
    tracemalloc.start()
    try:
        planner(problem.grid, problem.start, problem.goal, sweep.config)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return result, times, peak / 1024.0


def sample(
    name: str, problem: Problem, result: PlanResult, times: list[float], peak: float | None
) -> Sample:
    ratio = None
    if result.reached and problem.optimal:
        ratio = result.length / problem.optimal
    return Sample(
        planner=name,
        source=problem.source,
        map=problem.name,
        side=max(problem.grid.width, problem.grid.height),
        cells=problem.grid.cells,
        density=round(problem.density, 4),
        seed=problem.seed,
        time_ms=statistics.median(times),
        runs=len(times),
        reached=result.reached,
        length=result.length,
        optimal=problem.optimal,
        length_ratio=ratio,
        nodes_expanded=int(result.stats.get("nodes_expanded", result.steps)),
        peak_kib=peak,
    )


@dataclass
class Study:
    """Everything a run measured."""

    samples: list[Sample] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    """Planner -> why it stopped being given larger grids."""

    def exponents(self) -> dict[str, float]:
        """Slope of log(median time) against log(cells) on the random maps, per planner."""
        out = {}
        for planner in dict.fromkeys(s.planner for s in self.samples):
            by_cells: dict[int, list[float]] = {}
            for s in self.samples:
                if s.planner == planner and s.source == "random":
                    by_cells.setdefault(s.cells, []).append(s.time_ms)
            if len(by_cells) >= 2:
                x = np.log(list(by_cells))
                y = np.log([statistics.median(v) for v in by_cells.values()])
                out[planner] = float(np.polyfit(x, y, 1)[0])
        return out

    def to_json(self) -> dict[str, object]:
        return {
            "paper_claim": PAPER_CLAIM,
            "exponents": self.exponents(),
            "skipped": self.skipped,
            "samples": [asdict(s) for s in self.samples],
        }


Progress = Callable[[int, int, str], None]
"""Told ``(done, total, label)`` before each planner-problem pair, in cells of work, since
planning time grows with the grid (so the time left is not badly underestimated)."""


def run(
    sweep: Sweep, extra: dict[str, Planner] | None = None, progress: Progress | None = None
) -> Study:
    """Run the sweep; ``extra`` planners (references) run beside ours."""
    planners = {name: PLANNERS[name] for name in sweep.planners} | (extra or {})
    queue = problems(sweep)
    total = sum(p.grid.cells for p in queue) * len(planners)
    done = 0
    limit: dict[str, tuple[int, str]] = {}  # planner -> (largest cells it may take, why)
    traced: set[tuple[str, str, int]] = set()
    study = Study()
    for problem, (name, planner) in itertools.product(queue, planners.items()):
        if progress:
            progress(done, total, f"{name} on {problem.name}")
        done += problem.grid.cells
        cells = problem.grid.cells
        if name in limit and cells > limit[name][0]:
            study.skipped.setdefault(name, limit[name][1])
            continue
        key = (name, problem.source, cells)
        try:
            result, times, peak = measure(planner, problem, sweep, key not in traced)
        except GridTooLargeError as exc:
            study.skipped.setdefault(name, str(exc))
            limit[name] = (cells - 1, str(exc))
            continue
        traced.add(key)
        study.samples.append(sample(name, problem, result, times, peak))
        larger = [p.grid.cells for p in queue if p.grid.cells > cells]
        median_s = statistics.median(times) / 1e3
        if larger and median_s * min(larger) / cells > sweep.budget_s and name not in limit:
            limit[name] = (
                cells,
                f"grids above {cells} cells skipped: {median_s:.2f} s on {problem.name} "
                f"would be over the {sweep.budget_s:g} s budget at {min(larger)} cells",
            )
    if progress:
        progress(total, total, "done")
    return study
