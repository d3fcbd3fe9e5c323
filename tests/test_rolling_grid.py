"""The rolling grid: shifts keep world memory, layers paint what they should."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.core.rolling_grid import GridConfig, RollingGrid
from companion.core.types import Evidence, Geofence, TrackEstimate

CONFIG = GridConfig(size_m=10.0, resolution_m=0.5)


def grid_at(north: float, east: float, **config: object) -> RollingGrid:
    g = RollingGrid(CONFIG.model_copy(update=config), vehicle_radius_m=0.4)
    g.recentre(north, east)
    return g


def track(
    n: float, e: float, v: tuple[float, float] = (0.0, 0.0), size: float = 1.0, sigma: float = 0.0
) -> TrackEstimate:
    cov = np.zeros((4, 4))
    cov[0, 0] = cov[1, 1] = sigma**2
    return TrackEstimate(1, (n, e), v, cov, (size, size), "circle", True, 1.0, 3, ("s",), 0.0)


@given(st.integers(-25, 25), st.integers(-25, 25), st.integers(0, 2**32 - 1))
def test_shift_by_k_then_back_restores_the_overlap(kx: int, ky: int, seed: int) -> None:
    g = grid_at(0.0, 0.0)
    rng = np.random.default_rng(seed)
    layer = np.where(
        rng.random(g.point_stamps.shape) < 0.3, rng.random(g.point_stamps.shape), -math.inf
    )
    g.point_stamps = layer.copy()
    g.recentre(ky * g.resolution, kx * g.resolution)
    g.recentre(0.0, 0.0)
    n = g.cells
    keep = np.zeros((n, n), dtype=np.bool_)
    rows = slice(max(ky, 0), max(n + min(ky, 0), 0))  # the cells inside both windows
    cols = slice(max(kx, 0), max(n + min(kx, 0), 0))
    keep[rows, cols] = True
    np.testing.assert_array_equal(g.point_stamps[keep], layer[keep])
    assert np.all(np.isneginf(g.point_stamps[~keep]))


def test_world_memory_survives_a_shift() -> None:
    g = grid_at(0.0, 0.0)
    g.remember_points([Evidence("s", 5.0, ((1.2, 2.3),))])
    g.recentre(3.0, -2.0)
    x, y = g.to_cell(1.2, 2.3)
    assert g.point_stamps[y, x] == 5.0
    assert g.point_stamps.max() == 5.0


def test_points_are_inflated_by_the_radius_and_margin_and_decay() -> None:
    g = grid_at(0.0, 0.0, point_decay_s=2.0)
    g.remember_points([Evidence("s", 10.0, ((0.25, 0.25),))])
    occupied = g.occupancy([], now=11.0)
    n, e = g.centres()
    reach = np.hypot(n[:, None] - 0.25, e[None, :] - 0.25)
    assert occupied[reach <= 0.5].all()  # the cell itself and its neighbours
    assert not occupied[reach > 0.4 + 0.3 + g.resolution].any()
    assert not g.occupancy([], now=12.5).any()  # forgotten after point_decay_s


def test_a_track_is_inflated_by_radius_margin_and_uncertainty() -> None:
    g = grid_at(0.0, 0.0)
    occupied = g.occupancy([track(2.0, 0.0, size=1.0, sigma=0.25)], 0.0)
    n, e = g.centres()
    reach = np.hypot(n[:, None] - 2.0, e[None, :] - 0.0)
    grow = 0.5 + 0.4 + 0.3 + 2 * 0.25
    np.testing.assert_array_equal(occupied, reach <= grow)


def test_a_moving_track_is_painted_along_its_predicted_positions() -> None:
    g = grid_at(0.0, 0.0, prediction_horizon_s=1.0)
    occupied = g.occupancy([track(-3.0, 0.0, v=(2.0, 0.0), size=0.2)], 0.0)
    x, y = g.to_cell(-1.0, 0.0)  # where it will be in 1 s
    assert occupied[y, x]
    x, y = g.to_cell(2.5, 0.0)
    assert not occupied[y, x]


def test_the_geofence_blocks_what_lies_outside_it() -> None:
    g = RollingGrid(CONFIG, 0.4, Geofence(-100.0, 2.0, -100.0, 100.0))
    g.recentre(0.0, 0.0)
    occupied = g.occupancy([], 0.0)
    n, _ = g.centres()
    assert occupied[n > 2.0 - 0.7].all()
    assert not occupied[n < 2.0 - 0.7 - g.resolution].any()


@pytest.mark.parametrize(("north", "east"), [(0.1, 0.1), (-7.3, 12.9), (100.0, -50.2)])
def test_cells_and_world_points_agree(north: float, east: float) -> None:
    g = grid_at(north, east)
    cell = g.to_cell(north, east)
    assert g.inside(cell)
    n, e = g.to_world(cell)
    assert abs(n - north) <= g.resolution / 2
    assert abs(e - east) <= g.resolution / 2
