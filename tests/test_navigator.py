"""The navigator cannot trap itself: remembered virtual cells never cut the way forward."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from companion.core import descent
from companion.core.config import NAVIGATION_BUDGETS
from companion.core.descent import PlannerConfig
from companion.core.grid import Grid, connected
from companion.core.navigator import (
    Navigator,
    NavigatorConfig,
    along,
    coarse_route,
    nearest_free,
    path_length_cells,
    visible_carrot,
)
from companion.core.rolling_grid import GridConfig, RollingGrid

pytestmark = pytest.mark.own_clock

GRID = GridConfig(size_m=10.0, resolution_m=0.5)  # 20 x 20 cells


def navigator() -> Navigator:
    return Navigator(NavigatorConfig(), PlannerConfig(descent=NAVIGATION_BUDGETS))


def window() -> RollingGrid:
    grid = RollingGrid(GRID, vehicle_radius_m=0.3)
    grid.recentre(0.0, 0.0)
    return grid


def moves(decision_velocity: np.ndarray) -> bool:
    return bool(np.hypot(*decision_velocity[:2]) > 0.05)


def test_a_pocket_of_remembered_cells_around_the_vehicle_is_forgotten_not_hovered_in() -> None:
    """The stall seen in real time: virtual cells remembered from earlier ticks close a ring
    around the vehicle, the target falls back to its own cell (``direct``, local goal = its own
    cell), and it hovers until they decay 20 s later."""
    grid, nav = window(), navigator()
    occupancy = np.zeros((grid.cells, grid.cells), dtype=np.bool_)
    occupancy[:, 14] = True  # a wall east of the vehicle with a gap in the north
    occupancy[17:, 14] = False
    x, y = grid.to_cell(0.0, 0.0)
    ring = [(x + dx, y + dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
    grid.remember_virtual(ring, now=0.0)
    goal = grid.to_world((18, y))  # beyond the wall
    decision = nav.decide(grid, occupancy, np.zeros(3), 0.0, goal, 5.0, 1.0, 0.05)
    assert decision.local_goal != grid.to_world((x, y)), decision.reasons
    assert moves(decision.setpoint.velocity)
    assert "virtual_forgotten" in decision.reasons


@settings(max_examples=150)
@given(
    st.integers(0, 2**32 - 1),
    st.floats(0.0, 0.3),
    st.floats(0.0, 0.6),
    st.integers(-6, 6),
    st.integers(-6, 6),
)
def test_with_any_memory_the_vehicle_moves_whenever_the_real_occupancy_has_a_way(
    seed: int, density: float, memory: float, gx: int, gy: int
) -> None:
    grid, nav = window(), navigator()
    rng = np.random.default_rng(seed)
    occupancy = rng.random((grid.cells, grid.cells)) < density
    x, y = grid.to_cell(0.0, 0.0)
    goal_cell = (x + gx, y + gy)
    occupancy[y, x] = occupancy[goal_cell[1], goal_cell[0]] = False
    virtual = np.argwhere(rng.random((grid.cells, grid.cells)) < memory)
    grid.remember_virtual([(int(c), int(r)) for r, c in virtual], now=0.0)
    goal = grid.to_world(goal_cell)
    decision = nav.decide(grid, occupancy, np.zeros(3), 0.0, goal, 5.0, 0.5, 0.05)
    if decision.reached or not connected(occupancy, (x, y), goal_cell):
        return
    assert decision.local_goal != grid.to_world((x, y)), decision.reasons
    assert moves(decision.setpoint.velocity)


def test_behind_a_wall_wider_than_the_window_it_follows_the_wall_not_hovers() -> None:
    """The goal lies beyond a wall that spans the whole window. The greedy fallback (the
    reachable cell nearest the goal) is the wall's foot right in front of the vehicle, where it
    would hover for ever, the window moving with it. The way out of the window is along the
    wall instead."""
    grid, nav = window(), navigator()
    occupancy = np.zeros((grid.cells, grid.cells), dtype=np.bool_)
    x, y = grid.to_cell(0.0, 0.0)
    occupancy[y + 2, :] = True
    goal = (60.0, 0.0)  # far north, beyond the wall and the 10 m window
    position = np.array([*grid.to_world((x, y + 1)), -5.0])  # at the wall's foot
    decision = nav.decide(grid, occupancy, position, 0.0, goal, 5.0, 0.0, 0.05)
    assert decision.local_goal != grid.to_world((x, y + 1)), decision.reasons
    assert abs(decision.setpoint.velocity[1]) > 0.5  # along the wall, east or west


def test_a_way_out_seen_across_a_wall_is_costed_by_the_way_round() -> None:
    """corridor-head-on's b1, outside the corridor's east wall, bound south: the edge cell in
    the corridor, across the wall, is nearer the goal by the straight line, but the way to it
    goes back round the wall's end (a detour of 10.6 m, beyond the 6 m look-ahead); the open
    edge beside the vehicle is the way out."""
    grid, nav = window(), navigator()
    occupancy = np.zeros((grid.cells, grid.cells), dtype=np.bool_)
    occupancy[:18, 4] = occupancy[:18, 8] = True  # the corridor's walls, open to the north
    position = np.array([*grid.to_world((9, 8)), -5.0])  # just east of the east wall
    goal = grid.to_world((4, -20))  # beyond the south edge, in the corridor's line
    decision = nav.decide(grid, occupancy, position, 0.0, goal, 5.0, 0.0, 0.05)
    assert decision.setpoint.velocity[0] < -0.5, decision.reasons  # south, not back north
    assert decision.local_goal is not None
    assert decision.local_goal[1] > position[1] - 0.25


def test_the_coarse_route_goes_through_a_gap_that_straddles_its_cells() -> None:
    """A wall with a gap two cells wide at an odd column, and a way round its end: pooled
    conservatively, both coarse cells over the gap were blocked and the route went round the
    wall (corridor-s193 flew 1.74 x optimal, flipping as the window's alignment changed)."""
    occupancy = np.zeros((40, 40), dtype=np.bool_)
    occupancy[19:24, :36] = True  # inflated: several cells thick
    occupancy[19:24, 21:23] = False
    for start in ((14, 5), (15, 6)):  # both alignments of the window
        path = coarse_route(occupancy, start, (14, 35))
        assert path, "a route exists"
        assert path_length_cells(path) < 40, path  # through the gap (34-35), not round the end (62)
        assert all(not occupancy[y, x] for x, y in path)


def test_the_nearest_free_cell_is_the_whole_windows_feature_transform_ties_and_all() -> None:
    """Searched in a growing square around the cell, the nearest free cell is the one the
    transform of the whole window gives, also where several are equally near (a grid is full
    of such ties, and a different pick would fly differently)."""
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(300):
        height, width = (int(n) for n in rng.integers(10, 120, size=2))
        yy, xx = np.ogrid[:height, :width]
        occupancy = np.zeros((height, width), dtype=np.bool_)
        for _ in range(int(rng.integers(1, 30))):
            cy, cx, r = (int(n) for n in rng.integers(0, [height, width, 20]))
            occupancy |= (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
        if occupancy.all():
            continue
        _, (iy, ix) = ndimage.distance_transform_edt(occupancy, return_indices=True)
        ys, xs = np.nonzero(occupancy)
        for k in rng.integers(0, len(xs), size=min(len(xs), 10)):
            x, y = int(xs[k]), int(ys[k])
            assert nearest_free(occupancy, (x, y)) == (int(ix[y, x]), int(iy[y, x]))
            checked += 1
    assert checked > 2000


def test_the_same_window_start_and_goal_reuse_the_last_descent_and_any_change_descends_anew() -> (
    None
):
    nav = navigator()
    blocked = np.zeros((20, 20), dtype=np.bool_)
    blocked[5:15, 10] = True
    first = nav.planned(blocked, (2, 10), (18, 10))
    assert nav.planned(blocked.copy(), (2, 10), (18, 10)) is first
    walled = blocked.copy()
    walled[4, 10] = True
    fresh = nav.planned(walled, (2, 10), (18, 10))
    assert fresh is not first
    assert fresh.path == descent.plan(Grid(walled), (2, 10), (18, 10), nav.planner).path
    moved = nav.planned(walled, (2, 11), (18, 10))
    assert moved.path[0] == (2, 11)
    nav.planner = PlannerConfig()  # another planner's config, the same window
    assert nav.planned(walled, (2, 11), (18, 10)) is not moved


def walks(max_step: int) -> st.SearchStrategy[list[tuple[int, int]]]:
    """Paths of distinct consecutive cells, steps of up to ``max_step`` cells each way (a coarse
    route's lines between corners are long ones). A travel of whole cells is drawn too: a path
    of straight steps ends on it exactly, where ``>`` and ``>=`` differ."""
    step = st.tuples(st.integers(-max_step, max_step), st.integers(-max_step, max_step)).filter(
        lambda d: d != (0, 0)
    )
    return st.lists(step, min_size=0, max_size=40).map(
        lambda steps: [
            (0, 0),
            *itertools.accumulate(steps, lambda a, d: (a[0] + d[0], a[1] + d[1])),
        ]
    )


@settings(max_examples=300, deadline=None)
@given(
    st.one_of(walks(1), walks(60)), st.one_of(st.integers(0, 80).map(float), st.floats(0.0, 80.0))
)
def test_the_local_goal_is_the_first_cell_of_the_route_as_far_as_the_lookahead_by_its_steps(
    path: list[tuple[int, int]], cells: float
) -> None:
    travelled, expected = 0.0, path[-1]
    for a, b in itertools.pairwise(path):
        travelled += math.hypot(b[0] - a[0], b[1] - a[1])
        if travelled >= cells:
            expected = b
            break
    assert along(np.array(path, dtype=np.int64), cells) == expected


@settings(max_examples=300, deadline=None)
@example([(0, 0), (1, 0), (2, 0), (3, 0)], 2.0)  # a travel that ends on a cell: it is within
@given(
    st.one_of(walks(1), walks(3)), st.one_of(st.integers(1, 12).map(float), st.floats(0.5, 12.0))
)
def test_in_the_open_the_carrot_is_the_farthest_cell_of_the_path_within_its_travel(
    path: list[tuple[int, int]], cells: float
) -> None:
    path = [(x + 100, y + 100) for x, y in path]  # all inside a window of 200 x 200 cells
    within, travelled = [], 0.0
    for a, b in itertools.pairwise(path):
        travelled += math.hypot(b[0] - a[0], b[1] - a[1])
        if travelled > cells:
            break
        within.append(b)
    expected = within[-1] if within else path[0]
    if expected == path[0] and len(path) > 1:  # never the vehicle's own cell: the first step
        expected = path[1]
    free = np.zeros((200, 200), dtype=np.bool_)
    assert visible_carrot(free, path, cells, (100.5, 100.5)) == expected


def test_the_carrot_is_the_last_cell_before_the_first_one_hidden_by_a_wall() -> None:
    occupancy = np.zeros((20, 20), dtype=np.bool_)
    occupancy[5, 3:8] = True  # a wall the path goes round by its east end
    path = [(5, 2), (6, 2), (7, 2), (8, 3), (8, 4), (8, 5), (8, 6), (7, 7), (6, 8), (5, 8)]
    # the line from the vehicle to (8, 6)'s centre crosses the wall's row at x = 7.375
    assert visible_carrot(occupancy, path, 12.0, (5.5, 2.5)) == (8, 5)
    assert visible_carrot(occupancy, path, 4.0, (5.5, 2.5)) == (8, 3)  # its travel ends first
