"""The seed paper's worked example: its P_g column, the formulas for g and p, and the path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.grid import SQRT2
from companion.core.polygon import ConvexPolygon
from companion.core.potential import (
    FieldConfig,
    PotentialField,
    attraction,
    boundary_term,
    g_square,
    repulsion,
)
from companion.study import paper_example
from companion.study.planners import apf

pytestmark = pytest.mark.own_clock

# The paper's "Resultant Force" table, P_g column, as printed (six decimals). (1.5, 1.5) appears
# twice in the paper; both rows are kept.
PAPER_PG = [
    ((0.5, 0.5), 5.0),
    ((1.5, 1.5), 3.605551),
    ((2.5, 2.5), 2.236068),
    ((3.5, 3.5), 1.0),
    ((0.5, 1.5), 4.242641),
    ((0.5, 2.5), 3.605551),
    ((0.5, 3.5), 3.162278),
    ((0.5, 4.5), 3.0),
    ((1.5, 1.5), 3.605551),
    ((1.5, 2.5), 2.828427),
    ((1.5, 3.5), 2.236068),
    ((1.5, 4.5), 2.0),
    ((1.5, 0.5), 4.472136),
    ((2.5, 0.5), 4.123106),
    ((2.5, 1.5), 3.162278),
    ((2.5, 3.5), 1.414214),
    ((3.5, 0.5), 4.0),
    ((3.5, 1.5), 3.0),
    ((3.5, 2.5), 2.0),
    ((3.5, 4.5), 0.0),
    ((2.5, 4.5), 1.0),
]

CONFIG = FieldConfig(attraction_gain=paper_example.ATTRACTION_GAIN)
ALL_CELLS = [(x, y) for y in range(paper_example.HEIGHT) for x in range(paper_example.WIDTH)]


@pytest.mark.parametrize(("centre", "expected"), PAPER_PG, ids=[str(c) for c, _ in PAPER_PG])
def test_attraction_reproduces_the_papers_pg_column(
    centre: tuple[float, float], expected: float
) -> None:
    pull = attraction((paper_example.HEIGHT, paper_example.WIDTH), paper_example.GOAL, 1.0)
    x, y = paper_example.centre_to_cell(centre)
    assert round(float(pull[y, x]), 6) == pytest.approx(expected, abs=5e-7)


def test_g_at_the_start_matches_errata_not_the_papers_table() -> None:
    """docs/method.md: the formula gives 10, 6, 10 at the corner index and 8, 4, 8 at the centre."""
    side = paper_example.OBSTACLE_SIDE
    at_corner = [float(g_square(0.0, 0.0, c, side)) for c in paper_example.OBSTACLE_CENTRES]
    at_centre = [float(g_square(0.5, 0.5, c, side)) for c in paper_example.OBSTACLE_CENTRES]
    assert at_corner == [10.0, 6.0, 10.0]
    assert at_centre == [8.0, 4.0, 8.0]


@pytest.mark.parametrize("cell", ALL_CELLS, ids=str)
def test_g_is_twice_the_manhattan_cell_distance(cell: tuple[int, int]) -> None:
    x, y = cell
    for centre in paper_example.OBSTACLE_CENTRES:
        ox, oy = paper_example.centre_to_cell(centre)
        g = float(g_square(float(x), float(y), centre, paper_example.OBSTACLE_SIDE))
        assert g == 2 * (abs(x - ox) + abs(y - oy))


def test_field_is_max_of_obstacle_repulsions_plus_attraction() -> None:
    grid = paper_example.grid()
    field = PotentialField.build(grid.blocked, paper_example.GOAL, CONFIG)
    for x, y in ALL_CELLS:
        p_i = [
            float(repulsion(g_square(float(x), float(y), c, 1.0), CONFIG.p_max))
            for c in paper_example.OBSTACLE_CENTRES
        ]
        p_g = math.hypot(x - paper_example.GOAL[0], y - paper_example.GOAL[1])
        assert field.total[y, x] == pytest.approx(max(p_i) + p_g, rel=1e-12)


def test_boundary_term_is_one_over_delta_inside_the_workspace() -> None:
    workspace = ConvexPolygon.rectangle(0.0, 0.0, paper_example.WIDTH, paper_example.HEIGHT)
    xs, ys = np.meshgrid(np.arange(4) + 0.5, np.arange(5) + 0.5)
    inside = boundary_term(xs, ys, workspace, paper_example.DELTA)
    assert np.allclose(inside, 1.0 / paper_example.DELTA)
    assert float(boundary_term(-1.0, 2.5, workspace, paper_example.DELTA)) < 1 / 0.2


def test_descent_reaches_the_goal_without_entering_an_obstacle() -> None:
    grid = paper_example.grid()
    result = apf.plan(grid, paper_example.START, paper_example.GOAL)
    assert result.reached
    assert result.path[0] == paper_example.START
    assert result.path[-1] == paper_example.GOAL
    assert all(grid.is_free(cell) for cell in result.path)
    # The shortest path without corner cutting: two diagonals and three straight steps.
    assert result.length == pytest.approx(2 * SQRT2 + 3)
