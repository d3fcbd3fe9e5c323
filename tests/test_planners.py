"""Every planner behind one interface; the exact ones against Moving AI's optimal lengths."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings

from companion.core.grid import Cell, Grid, connected
from companion.errors import GridTooLargeError
from companion.study.config import FloydConfig, GeneticConfig, StudyConfig
from companion.study.movingai import Scenario, parse_map, parse_scenarios
from companion.study.planners import PLANNERS, dp, floyd, ga
from tests.conftest import map_names
from tests.strategies import assert_legal_path, grids_with_endpoints

pytestmark = pytest.mark.own_clock

EXACT = ("astar", "jps", "dijkstra", "floyd", "dp")
SMALL_CELLS = 4096  # maps up to 64 x 64: every scenario row; larger maps: a sample
SAMPLE_ROWS = 12


def tolerance(row: Scenario) -> float:
    """1e-4, or the file's own precision when it prints fewer decimals (%g-style files)."""
    return max(1e-4, 0.5 * 10.0**-row.decimals) if row.decimals else 1e-4


def rows_for(grid: Grid, rows: list[Scenario]) -> list[Scenario]:
    if grid.cells <= SMALL_CELLS:
        return rows
    picks = np.linspace(0, len(rows) - 1, SAMPLE_ROWS).round().astype(int)
    return [rows[int(i)] for i in picks]


def scenario_files(movingai: Path, name: str) -> list[Path]:
    return [
        path
        for path in (
            movingai / name.replace(".map", "-random-1.scen"),
            movingai / "grid-scen" / f"{name}.scen",
        )
        if path.is_file()
    ]


@pytest.mark.parametrize("planner", ["astar", "jps", "dijkstra"])
@pytest.mark.parametrize("name", map_names())
def test_optimal_lengths_match_moving_ai(movingai: Path, name: str, planner: str) -> None:
    grid = parse_map(movingai / name)
    checked = 0
    for scen in scenario_files(movingai, name):
        for row in rows_for(grid, parse_scenarios(scen)):
            result = PLANNERS[planner](grid, row.start, row.goal, StudyConfig())
            assert result.reached, (scen.name, row)
            assert result.length == pytest.approx(row.optimal_length, abs=tolerance(row)), (
                scen.name,
                row,
            )
            assert_legal_path(grid, result.path)
            checked += 1
    assert checked >= SAMPLE_ROWS


@pytest.mark.parametrize("name", [n for n in map_names() if "32-32" in n or "48-48" in n])
def test_dp_matches_astar_on_small_maps(movingai: Path, name: str) -> None:
    grid = parse_map(movingai / name)
    rows = parse_scenarios(movingai / name.replace(".map", "-random-1.scen"))
    for row in rows[:: max(1, len(rows) // 60)]:
        result = dp.plan(grid, row.start, row.goal)
        assert result.length == pytest.approx(row.optimal_length, abs=1e-4), row
        assert_legal_path(grid, result.path)


@pytest.mark.parametrize("name", [n for n in map_names() if "32-32" in n])
def test_floyd_matches_the_optimum_on_maps_it_takes(movingai: Path, name: str) -> None:
    grid = parse_map(movingai / name)
    for row in parse_scenarios(movingai / name.replace(".map", "-random-1.scen"))[:5]:
        result = floyd.plan(grid, row.start, row.goal)
        assert result.length == pytest.approx(row.optimal_length, abs=1e-4), row


def test_floyd_refuses_grids_above_its_limit() -> None:
    grid = Grid(np.zeros((10, 10), dtype=np.bool_))
    config = StudyConfig(floyd=FloydConfig(max_cells=99))
    with pytest.raises(GridTooLargeError, match=r"100 cells is above the limit of 99.*max_cells"):
        floyd.plan(grid, (0, 0), (9, 9), config)


@settings(max_examples=60)
@given(grids_with_endpoints(max_side=14))
def test_exact_planners_agree_and_report_unreachable(case: tuple[Grid, Cell, Cell]) -> None:
    grid, start, goal = case
    results = [PLANNERS[name](grid, start, goal, StudyConfig()) for name in EXACT]
    reachable = connected(grid.blocked, start, goal)
    for result in results:
        assert result.reached == reachable, result.planner
        assert result.path[0] == start
        if reachable:
            assert result.path[-1] == goal
            assert_legal_path(grid, result.path)
            assert math.isclose(result.length, results[0].length, abs_tol=1e-9), result.planner
        else:
            assert result.reason == "unreachable"


@settings(max_examples=40)
@given(grids_with_endpoints(max_side=14))
def test_apf_is_never_shorter_than_the_optimum(case: tuple[Grid, Cell, Cell]) -> None:
    grid, start, goal = case
    optimum = PLANNERS["astar"](grid, start, goal, StudyConfig())
    apf = PLANNERS["apf"](grid, start, goal, StudyConfig())
    assert apf.reached == optimum.reached
    if optimum.reached:
        assert apf.length >= optimum.length - 1e-9


def test_dp_value_is_a_field_without_local_minima() -> None:
    rows = ["..........", ".####.....", "....#.....", "....#..#..", "....#.....", ".........."]
    grid = Grid(np.array([[c == "#" for c in r] for r in rows]))
    value, _ = dp.cost_to_go(grid, (9, 5))
    for y in range(grid.height):
        for x in range(grid.width):
            if grid.is_free((x, y)) and (x, y) != (9, 5):
                lower = [value[n[1], n[0]] for n, _ in grid.neighbours((x, y))]
                assert min(lower) < value[y, x], (x, y)


LIGHT = StudyConfig(ga=GeneticConfig(population=20, generations=25))


def test_ga_repeats_with_the_same_seed() -> None:
    blocked = np.random.default_rng(3).random((20, 20)) < 0.15
    blocked[0, 0] = blocked[19, 19] = False
    grid = Grid(blocked)
    first = ga.plan(grid, (0, 0), (19, 19), LIGHT)
    again = ga.plan(grid, (0, 0), (19, 19), LIGHT)
    assert first.path == again.path
    assert first.stats == again.stats


def test_ga_finds_the_straight_line_in_free_space() -> None:
    grid = Grid(np.zeros((12, 20), dtype=np.bool_))
    result = ga.plan(grid, (0, 0), (19, 11), LIGHT)
    assert result.reached
    assert result.stats["collision_free"] == 1
    assert result.length == pytest.approx(8 + 11 * math.sqrt(2))  # octile: the optimum
    assert_legal_path(grid, result.path)


def test_ga_reports_a_colliding_best_path_as_not_reached() -> None:
    blocked = np.zeros((9, 9), dtype=np.bool_)
    blocked[:, 4] = True  # a wall with no gap: nothing is collision-free
    result = ga.plan(Grid(blocked), (0, 4), (8, 4), LIGHT)
    assert not result.reached
    assert result.reason == "no_path_found"
    assert result.stats["collision_free"] == 0
    assert result.stats["collisions"] >= 1
    assert result.path[0] == (0, 4)
    assert result.path[-1] == (8, 4)


def test_ga_decoded_steps_are_moves_to_neighbours() -> None:
    cells = ga.decode((0, 0), np.array([[7, 3], [2, 9]]), (9, 9))
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max() == 1
    assert (steps.sum(axis=1) > 0).all()
