"""Properties of the potential-field descent with virtual-obstacle escapes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given

from companion.core import descent
from companion.core.descent import DescentConfig, PlannerConfig
from companion.core.grid import Cell, Grid, components, connected
from companion.errors import PlanningInputError
from tests.strategies import assert_legal_path, grids_with_endpoints

pytestmark = pytest.mark.own_clock


@given(grids_with_endpoints())
def test_path_stays_on_free_cells_inside_the_grid(case: tuple[Grid, Cell, Cell]) -> None:
    grid, start, goal = case
    result = descent.plan(grid, start, goal)
    assert result.path[0] == start
    assert_legal_path(grid, result.path)


@given(grids_with_endpoints())
def test_reaches_the_goal_whenever_a_path_exists(case: tuple[Grid, Cell, Cell]) -> None:
    grid, start, goal = case
    result = descent.plan(grid, start, goal)  # default budgets exceed these grids' free space
    if connected(grid.blocked, start, goal):
        assert result.reached, result.detail
        assert result.path[-1] == goal
        assert result.reason is None
    else:
        assert not result.reached
        assert result.reason == "unreachable"
        assert result.path == (start,)


@given(grids_with_endpoints())
def test_virtual_obstacles_are_free_cells_never_the_goal(case: tuple[Grid, Cell, Cell]) -> None:
    grid, start, goal = case
    result = descent.plan(grid, start, goal)
    assert len(set(result.virtual_obstacles)) == len(result.virtual_obstacles)
    assert all(grid.is_free(v) for v in result.virtual_obstacles)
    assert goal not in result.virtual_obstacles


@given(grids_with_endpoints())
def test_same_input_gives_the_same_plan(case: tuple[Grid, Cell, Cell]) -> None:
    grid, start, goal = case
    first, second = descent.plan(grid, start, goal), descent.plan(grid, start, goal)
    assert first.path == second.path
    assert first.virtual_obstacles == second.virtual_obstacles
    if first.field is None or second.field is None:  # unreachable: no field was made
        assert first.field is second.field
    else:
        np.testing.assert_array_equal(first.field.total, second.field.total)


def u_trap() -> tuple[Grid, Cell, Cell]:
    """A U open towards the start: the goal lies behind its base, a local minimum inside it."""
    blocked = np.zeros((15, 15), dtype=np.bool_)
    blocked[3:12, 9] = True  # base of the U, between start and goal
    blocked[3, 4:10] = True
    blocked[11, 4:10] = True
    return Grid(blocked), (1, 7), (13, 7)


def test_u_trap_is_escaped_with_virtual_obstacles() -> None:
    grid, start, goal = u_trap()
    result = descent.plan(grid, start, goal)
    assert result.reached
    assert result.virtual_obstacles, "the U's pocket is a local minimum"
    assert_legal_path(grid, result.path)


def test_tiny_budgets_fail_with_a_reason() -> None:
    grid, start, goal = u_trap()
    no_escapes = PlannerConfig(descent=DescentConfig(max_virtual_obstacles=0))
    result = descent.plan(grid, start, goal, no_escapes)
    assert not result.reached
    assert result.reason == "budget_exhausted"
    assert result.detail is not None
    assert "virtual obstacles" in result.detail
    few_steps = descent.plan(grid, start, goal, PlannerConfig(descent=DescentConfig(max_steps=3)))
    assert few_steps.reason == "budget_exhausted"
    assert few_steps.steps == 3


@pytest.mark.parametrize(
    ("start", "goal", "message"),
    [((-1, 0), (2, 2), "outside"), ((0, 0), (9, 2), "outside"), ((1, 1), (2, 2), "blocked")],
    ids=["start-outside", "goal-outside", "start-blocked"],
)
def test_bad_endpoints_are_refused(start: Cell, goal: Cell, message: str) -> None:
    blocked = np.zeros((4, 4), dtype=np.bool_)
    blocked[1, 1] = True
    with pytest.raises(PlanningInputError, match=message):
        descent.plan(Grid(blocked), start, goal)


@pytest.mark.parametrize("pattern", range(256), ids=lambda p: f"{p:08b}")
def test_local_connectivity_test_agrees_with_labelling(pattern: int) -> None:
    """For every 3 x 3 neighbourhood: the ring test says 'safe' iff blocking the centre keeps the
    free neighbours of the centre in one component (checked by labelling a padded 5 x 5)."""
    ring = [(-1, -1), (0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0)]
    occupied = np.ones((5, 5), dtype=np.bool_)
    occupied[2, 2] = False
    for bit, (dx, dy) in enumerate(ring):
        occupied[2 + dy, 2 + dx] = not (pattern >> bit) & 1
    grid = Grid(occupied)
    neighbours = [cell for cell, _ in grid.neighbours((2, 2))]
    blocked = occupied.copy()
    blocked[2, 2] = True
    labels = components(blocked)
    expected = len({labels[y, x] for x, y in neighbours}) <= 1 and bool(neighbours)
    assert descent.keeps_neighbours_connected(occupied, 2, 2) == expected


def test_a_virtual_obstacle_never_cuts_the_vehicle_off_from_the_goal() -> None:
    """The start is a local minimum in the middle of a one-cell corridor (both sides are further
    from the goal). Blocking it splits the corridor; the tie-break prefers the right, a dead end,
    so the descent must leave by the left, the only side that still leads to the goal."""
    rows = [
        "###########",
        "#.........#",
        "#.#########",
        "#....G#####",
        "###########",
    ]
    grid = Grid(np.array([[ch == "#" for ch in row] for row in rows]))
    result = descent.plan(grid, (5, 1), (5, 3))
    assert result.reached
    assert result.virtual_obstacles[0] == (5, 1)
    assert result.path[1] == (4, 1)
    assert result.stats["pocket_floods"] >= 1
    assert_legal_path(grid, result.path)
