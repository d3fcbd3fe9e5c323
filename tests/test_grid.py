"""Reachability on the grid by floods, against connected-component labelling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.core.grid import (
    DIAGONAL_COST,
    ORTHOGONAL_COST,
    SQRT2,
    Cell,
    Grid,
    components,
    connected,
    goal_side,
    open_travel,
    path_length,
    region,
    travel,
)
from companion.core.search import search
from tests.strategies import grids_with_endpoints

pytestmark = pytest.mark.own_clock


@given(grids_with_endpoints())
def test_connected_agrees_with_labelling(case: tuple[Grid, Cell, Cell]) -> None:
    grid, a, b = case
    labels = components(grid.blocked)
    assert connected(grid.blocked, a, b) == (labels[a[1], a[0]] == labels[b[1], b[0]])


@given(grids_with_endpoints(), st.lists(st.integers(0, 2**16), min_size=1, max_size=8))
def test_goal_side_names_the_seeds_labelling_joins_to_the_goal(
    case: tuple[Grid, Cell, Cell], picks: list[int]
) -> None:
    """Whenever the goal is joined to one seed at least, as the descent guarantees."""
    grid, start, goal = case
    free = np.argwhere(~grid.blocked)
    seeds = [start, *((int(free[p % len(free)][1]), int(free[p % len(free)][0])) for p in picks)]
    labels = components(grid.blocked)
    expected = [labels[y, x] == labels[goal[1], goal[0]] for x, y in seeds]
    if any(expected):
        assert goal_side(grid.blocked, seeds, goal) == expected


def test_a_pocket_beside_the_way_is_not_the_goal_side() -> None:
    """A corridor's cell blocked (the descent's virtual obstacle at 3, 1) between a dead end and
    the way to the goal: only the neighbour on the way leads there."""
    rows = [
        "#######",
        "#..#..#",
        "#######",
    ]
    blocked = np.array([[ch == "#" for ch in row] for row in rows])
    assert goal_side(blocked, [(2, 1), (4, 1)], (5, 1)) == [False, True]


@given(grids_with_endpoints())
def test_travel_is_the_shortest_legal_path_within_the_diagonals_one_percent(
    case: tuple[Grid, Cell, Cell],
) -> None:
    grid, start, goal = case
    lengths = travel(grid.blocked, start)
    assert np.array_equal(np.isfinite(lengths), region(grid.blocked, start))
    exact = search(grid, start, goal, "dijkstra", 0.0)
    if not exact.reached:
        assert lengths[goal[1], goal[0]] == np.inf
        return
    shortest = path_length(exact.path)
    low = DIAGONAL_COST / ORTHOGONAL_COST / SQRT2  # a diagonal 1.4 for sqrt 2
    assert low * shortest - 1e-9 <= lengths[goal[1], goal[0]] <= shortest + 1e-9


def test_travel_in_the_open_is_open_travel_so_a_detour_is_zero_there() -> None:
    lengths = travel(np.zeros((30, 30), dtype=np.bool_), (10, 12))
    ys, xs = np.mgrid[0:30, 0:30]
    np.testing.assert_allclose(lengths, open_travel(xs - 10, ys - 12), atol=1e-12)
