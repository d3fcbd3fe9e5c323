"""A genetic algorithm over paths: chromosomes are waypoint lists, seeded so results repeat.

An individual is 0..``waypoints`` intermediate cells; it is decoded into an 8-connected path by
joining start, waypoints and goal with digital straight lines (each step moves the major axis by
one and the minor by the rounded slope, so a segment costs its octile length in free space).
Fitness to minimise: ``length + collision_penalty * collisions``, a collision being a blocked
cell on the path or a diagonal step that cuts a blocked corner. Each generation keeps the
``elite``, then fills the population with children of tournament-selected parents: one-point
crossover of the waypoint lists, then mutations (move a waypoint, insert one, delete one).
The best individual is reported, with whether it is collision-free.
"""

from __future__ import annotations

import itertools

import numpy as np
import numpy.typing as npt

from companion.core.grid import SQRT2, Cell, Grid, cells_of
from companion.core.planning import PlanResult, check_endpoints
from companion.study.config import GeneticConfig, StudyConfig

NAME = "ga"

Waypoints = npt.NDArray[np.int64]
"""(k, 2) cells ``(x, y)``."""


def decode(start: Cell, waypoints: Waypoints, goal: Cell) -> npt.NDArray[np.int64]:
    """The cells ``(x, y)`` of the path through ``waypoints``, start and goal included."""
    corners = np.vstack(([start], waypoints.reshape(-1, 2), [goal]))
    pieces = [corners[:1]]
    for a, b in itertools.pairwise(corners):
        delta = b - a
        steps = int(np.abs(delta).max())
        if steps == 0:
            continue
        t = np.arange(1, steps + 1)[:, None] / steps
        pieces.append(a + np.rint(t * delta).astype(np.int64))
    return np.vstack(pieces)


def fitness(
    cells: npt.NDArray[np.int64], blocked: npt.NDArray[np.bool_], penalty: float
) -> tuple[float, int]:
    """``(length + penalty * collisions, collisions)`` of a decoded path."""
    xs, ys = cells[:, 0], cells[:, 1]
    collisions = int(blocked[ys, xs].sum())
    step = np.diff(cells, axis=0)
    diagonal = (step[:, 0] != 0) & (step[:, 1] != 0)
    if diagonal.any():
        x0, y0 = xs[:-1][diagonal], ys[:-1][diagonal]
        x1, y1 = xs[1:][diagonal], ys[1:][diagonal]
        collisions += int((blocked[y0, x1] | blocked[y1, x0]).sum())
    length = float(len(step) + (SQRT2 - 1.0) * diagonal.sum())
    return length + penalty * collisions, collisions


class _Evolution:
    """One run's random state and the operators that use it."""

    def __init__(self, grid: Grid, config: GeneticConfig) -> None:
        self.config = config
        self.rng = np.random.default_rng(config.seed)
        self.free = np.argwhere(~grid.blocked)[:, ::-1]  # (x, y)
        self.size = np.array([grid.width, grid.height])
        self.spread = max(1.0, 0.1 * float(self.size.max()))

    def random_individual(self) -> Waypoints:
        count = int(self.rng.integers(0, self.config.waypoints + 1))
        return self.free[self.rng.integers(0, len(self.free), size=count)]

    def select(self, population: list[Waypoints], scores: npt.NDArray[np.float64]) -> Waypoints:
        drawn = self.rng.integers(0, len(population), size=self.config.tournament)
        return population[int(drawn[np.argmin(scores[drawn])])]

    def crossover(self, a: Waypoints, b: Waypoints) -> Waypoints:
        if self.rng.random() >= self.config.crossover_rate:
            return a.copy()
        cut_a = int(self.rng.integers(0, len(a) + 1))
        cut_b = int(self.rng.integers(0, len(b) + 1))
        return np.vstack((a[:cut_a].reshape(-1, 2), b[cut_b:].reshape(-1, 2)))[
            : self.config.waypoints
        ]

    def mutate(self, child: Waypoints) -> Waypoints:
        rate, rng = self.config.mutation_rate, self.rng
        if len(child) and rng.random() < rate:  # move one waypoint
            i = int(rng.integers(0, len(child)))
            moved = child[i] + np.rint(rng.normal(0.0, self.spread, 2)).astype(np.int64)
            child = child.copy()
            child[i] = np.clip(moved, 0, self.size - 1)
        if len(child) < self.config.waypoints and rng.random() < rate:  # insert one
            i = int(rng.integers(0, len(child) + 1))
            cell = self.free[int(rng.integers(0, len(self.free)))]
            child = np.insert(child.reshape(-1, 2), i, cell, axis=0)
        if len(child) and rng.random() < rate:  # delete one
            child = np.delete(child, int(rng.integers(0, len(child))), axis=0)
        return child.reshape(-1, 2)


def plan(grid: Grid, start: Cell, goal: Cell, config: StudyConfig | None = None) -> PlanResult:
    """Evolve waypoint paths; the fittest individual of the last generation is the plan."""
    check_endpoints(grid, start, goal)
    ga = (config or StudyConfig()).ga
    evolution = _Evolution(grid, ga)
    population = [np.zeros((0, 2), dtype=np.int64)]  # the straight line is always a candidate
    population += [evolution.random_individual() for _ in range(ga.population - 1)]
    evaluations = 0

    def score(individuals: list[Waypoints]) -> npt.NDArray[np.float64]:
        nonlocal evaluations
        evaluations += len(individuals)
        return np.array(
            [
                fitness(decode(start, w, goal), grid.blocked, ga.collision_penalty)[0]
                for w in individuals
            ]
        )

    scores = score(population)
    for _ in range(ga.generations - 1):
        order = np.argsort(scores, kind="stable")
        elite = [population[int(i)] for i in order[: ga.elite]]
        children = [
            evolution.mutate(
                evolution.crossover(
                    evolution.select(population, scores), evolution.select(population, scores)
                )
            )
            for _ in range(ga.population - len(elite))
        ]
        population = elite + children
        scores = np.concatenate((scores[order[: ga.elite]], score(children)))
    best = population[int(np.argmin(scores))]
    cells = decode(start, best, goal)
    _, collisions = fitness(cells, grid.blocked, ga.collision_penalty)
    path = cells_of(cells)
    stats = {
        "nodes_expanded": evaluations,
        "generations": ga.generations,
        "collisions": collisions,
        "collision_free": int(collisions == 0),
        "waypoints": len(best),
    }
    if collisions:
        detail = f"the best path after {ga.generations} generations has {collisions} collisions"
        return PlanResult(NAME, False, path, "no_path_found", detail, stats=stats)
    return PlanResult(NAME, True, path, stats=stats)
