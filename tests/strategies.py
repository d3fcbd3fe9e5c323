"""Hypothesis strategies and checks shared by the planner tests."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import strategies as st

from companion.core.grid import Cell, Grid


@st.composite
def grids_with_endpoints(draw: st.DrawFn, max_side: int = 24) -> tuple[Grid, Cell, Cell]:
    """A random occupancy grid (density 0..45 %) and two free cells on it."""
    height, width = draw(st.integers(2, max_side)), draw(st.integers(2, max_side))
    density = draw(st.floats(0.0, 0.45))
    seed = draw(st.integers(0, 2**32 - 1))
    blocked = np.random.default_rng(seed).random((height, width)) < density
    free = np.argwhere(~blocked)
    if len(free) < 2:
        blocked[0, 0] = blocked[-1, -1] = False
        free = np.argwhere(~blocked)
    i, j = draw(st.integers(0, len(free) - 1)), draw(st.integers(0, len(free) - 1))
    (sy, sx), (gy, gx) = free[i], free[j]
    return Grid(blocked), (int(sx), int(sy)), (int(gx), int(gy))


def assert_legal_path(grid: Grid, path: tuple[Cell, ...]) -> None:
    """Every cell free and inside; every step to an 8-neighbour without cutting a corner."""
    for cell in path:
        assert grid.is_free(cell), f"{cell} is blocked or outside"
    for (x0, y0), (x1, y1) in itertools.pairwise(path):
        dx, dy = x1 - x0, y1 - y0
        assert max(abs(dx), abs(dy)) == 1, f"step {(x0, y0)} -> {(x1, y1)} is not to a neighbour"
        if dx and dy:
            assert grid.is_free((x1, y0)), "diagonal cuts a corner"
            assert grid.is_free((x0, y1)), "diagonal cuts a corner"
