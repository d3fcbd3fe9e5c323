"""Jump point search: A*'s optimum with fewer cells expanded."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from companion.core.grid import BoolGrid, Cell, Grid
from companion.core.jump_points import jump_point_search
from companion.core.search import astar
from tests.strategies import assert_legal_path, grids_with_endpoints

pytestmark = pytest.mark.own_clock


def assert_a_stars_optimum(case: tuple[Grid, Cell, Cell]) -> None:
    grid, start, goal = case
    jumped, searched = jump_point_search(grid, start, goal), astar(grid, start, goal)
    assert jumped.reached == searched.reached
    assert jumped.path[0] == start
    if searched.reached:
        assert jumped.path[-1] == goal
        assert_legal_path(grid, jumped.path)
        assert math.isclose(jumped.length, searched.length, abs_tol=1e-9)
    else:
        assert jumped.reason == "unreachable"


@settings(max_examples=300)
@given(grids_with_endpoints(max_side=40))
def test_jump_point_search_finds_the_optimum_a_star_finds(case: tuple[Grid, Cell, Cell]) -> None:
    assert_a_stars_optimum(case)


@settings(max_examples=60)
@given(grids_with_endpoints(max_side=150))
def test_jump_point_search_finds_a_stars_optimum_on_grids_wider_than_a_word(
    case: tuple[Grid, Cell, Cell],
) -> None:
    """The runs read 64 cells a word: grids of up to 150 cells a side cross two words' edges."""
    assert_a_stars_optimum(case)


def turned(
    blocked: BoolGrid, start: Cell, goal: Cell, mirrored: bool, transposed: bool
) -> tuple[Grid, Cell, Cell]:
    """A row's case as a run the other way along it (``mirrored``), or down a column."""
    width = blocked.shape[1]
    if mirrored:
        blocked = blocked[:, ::-1]
        start, goal = (width - 1 - start[0], start[1]), (width - 1 - goal[0], goal[1])
    if transposed:
        blocked = blocked.T
        start, goal = (start[1], start[0]), (goal[1], goal[0])
    return Grid(np.ascontiguousarray(blocked)), start, goal


WAYS = [
    pytest.param(mirrored, transposed, id=f"{'behind' if mirrored else 'ahead'}-{line}")
    for mirrored in (False, True)
    for transposed, line in ((False, "row"), (True, "column"))
]


@pytest.mark.parametrize(("mirrored", "transposed"), WAYS)
def test_an_open_run_crosses_words_edges_to_the_goal_without_a_stop(
    mirrored: bool, transposed: bool
) -> None:
    """Along 200 open cells (four words) the only jump point is the goal: a side cell read
    across a word's edge as blocked would force a stop there."""
    grid, start, goal = turned(
        np.zeros((3, 200), dtype=np.bool_), (0, 1), (199, 1), mirrored, transposed
    )
    result = jump_point_search(grid, start, goal)
    dx, dy = (int(np.sign(g - s)) for s, g in zip(start, goal, strict=True))
    assert result.path == tuple((start[0] + i * dx, start[1] + i * dy) for i in range(200))
    assert result.stats["nodes_expanded"] == 1


@pytest.mark.parametrize("edge", [62, 63, 64, 65, 126, 127, 128, 129])
@pytest.mark.parametrize(("mirrored", "transposed"), WAYS)
def test_a_run_stops_at_a_forced_neighbour_either_side_of_a_words_edge(
    edge: int, mirrored: bool, transposed: bool
) -> None:
    """A wall beside the run ends at ``edge``: the cell there is forced, the only way on to the
    goal beyond the wall's end. Three jump points are expanded: the start, that cell, and the
    diagonal's first step round the wall's end, whose run meets the goal."""
    blocked = np.zeros((3, 200), dtype=np.bool_)
    blocked[0, :edge] = True
    grid, start, goal = turned(blocked, (0, 1), (edge + 3, 0), mirrored, transposed)
    jumped, searched = jump_point_search(grid, start, goal), astar(grid, start, goal)
    assert jumped.reached
    assert jumped.length == pytest.approx(searched.length)
    assert jumped.stats["nodes_expanded"] == 3
