"""Jump point search: A*'s optimum with fewer cells expanded."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from companion.core.grid import Cell, Grid
from companion.core.jump_points import jump_point_search
from companion.core.search import astar
from tests.strategies import assert_legal_path, grids_with_endpoints

pytestmark = pytest.mark.own_clock


@settings(max_examples=300)
@given(grids_with_endpoints(max_side=40))
def test_jump_point_search_finds_the_optimum_a_star_finds(case: tuple[Grid, Cell, Cell]) -> None:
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


def test_jump_point_search_expands_fewer_cells_than_a_star_round_a_wall() -> None:
    blocked = np.zeros((60, 60), dtype=np.bool_)
    blocked[5:55, 30] = True  # a wall across the straight line
    grid, start, goal = Grid(blocked), (2, 30), (57, 30)
    jumped, searched = jump_point_search(grid, start, goal), astar(grid, start, goal)
    assert jumped.length == pytest.approx(searched.length)
    assert jumped.stats["nodes_expanded"] * 10 < searched.stats["nodes_expanded"]


def test_jump_point_search_stops_at_the_goal_in_the_middle_of_a_run() -> None:
    grid = Grid(np.zeros((5, 30), dtype=np.bool_))
    result = jump_point_search(grid, (0, 2), (17, 2))
    assert result.path == tuple((x, 2) for x in range(18))
