"""The rolling grid: shifts keep world memory, layers paint what they should."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import ndimage

from companion.core.rolling_grid import GridConfig, RollingGrid
from companion.core.types import Evidence, Geofence, TrackEstimate, Tracks

pytestmark = pytest.mark.own_clock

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
    occupied = g.occupancy(g.footprints(Tracks.of([], 0.0)), now=11.0)
    n, e = g.centres()
    reach = np.hypot(n[:, None] - 0.25, e[None, :] - 0.25)
    assert occupied[reach <= 0.5].all()  # the cell itself and its neighbours
    assert not occupied[reach > 0.4 + 0.3 + g.resolution].any()
    assert not g.occupancy(
        g.footprints(Tracks.of([], 0.0)), now=12.5
    ).any()  # forgotten after point_decay_s


def test_points_in_force_are_painted_after_a_newer_one_left_the_window() -> None:
    g = grid_at(0.0, 0.0, point_decay_s=2.0)
    half = g.cells // 2 * g.resolution
    g.remember_points([Evidence("s", 10.0, ((1.0, 1.0),))])
    g.remember_points([Evidence("s", 11.0, ((half - 0.5, 0.0),))])  # near the north edge
    g.recentre(-3.0, 0.0)  # the newer point leaves the window, the older stays
    assert not g.inside(g.to_cell(half - 0.5, 0.0))
    occupied = g.occupancy(g.footprints(Tracks.of([], 0.0)), now=11.5)
    x, y = g.to_cell(1.0, 1.0)
    assert occupied[y, x]


def test_points_after_a_quiet_spell_are_painted_where_they_lie() -> None:
    g = grid_at(0.0, 0.0, point_decay_s=2.0)
    none = g.footprints(Tracks.of([], 0.0))
    assert not g.occupancy(none, now=0.0).any()  # never any points
    g.recentre(2.0, -1.0)
    g.remember_points([Evidence("s", 10.0, ((3.0, 0.0),))])
    assert g.occupancy(none, now=10.5)[g.to_cell(3.0, 0.0)[::-1]]
    assert not g.occupancy(none, now=12.5).any()  # forgotten
    g.recentre(4.0, 1.0)
    g.remember_points([Evidence("s", 20.0, ((5.0, 2.0),))])
    occupied = g.occupancy(none, now=20.5)
    assert occupied[g.to_cell(5.0, 2.0)[::-1]]
    assert not occupied[g.to_cell(3.0, 0.0)[::-1]]


def test_a_track_is_inflated_by_radius_margin_and_uncertainty() -> None:
    g = grid_at(0.0, 0.0)
    occupied = g.occupancy(
        g.footprints(Tracks.of([track(2.0, 0.0, size=1.0, sigma=0.25)], 0.0)), 0.0
    )
    n, e = g.centres()
    reach = np.hypot(n[:, None] - 2.0, e[None, :] - 0.0)
    grow = 0.5 + 0.4 + 0.3 + 2 * 0.25
    np.testing.assert_array_equal(occupied, reach <= grow)


def test_a_moving_track_is_painted_along_its_predicted_positions() -> None:
    g = grid_at(0.0, 0.0, prediction_horizon_s=1.0)
    occupied = g.occupancy(
        g.footprints(Tracks.of([track(-3.0, 0.0, v=(2.0, 0.0), size=0.2)], 0.0)), 0.0
    )
    x, y = g.to_cell(-1.0, 0.0)  # where it will be in 1 s
    assert occupied[y, x]
    x, y = g.to_cell(2.5, 0.0)
    assert not occupied[y, x]


def test_the_geofence_blocks_what_lies_outside_it() -> None:
    g = RollingGrid(CONFIG, 0.4, Geofence(-100.0, 2.0, -100.0, 100.0))
    g.recentre(0.0, 0.0)
    occupied = g.occupancy(g.footprints(Tracks.of([], 0.0)), 0.0)
    n, _ = g.centres()
    assert occupied[n > 2.0 - 0.7].all()
    assert not occupied[n < 2.0 - 0.7 - g.resolution].any()


edges = st.one_of(st.floats(-60.0, 60.0), st.integers(-240, 240).map(lambda k: k / 4))
"""Any edge, and edges that put a centre exactly on the fence less the margin (0.5 m here)."""


@given(
    st.floats(-50.0, 50.0),
    st.floats(-50.0, 50.0),
    st.lists(edges, min_size=4, max_size=4),
    st.sampled_from([0.1, 0.25, 0.3, 0.5, 1.0 / 3.0]),
)
def test_the_geofence_layer_is_the_centres_outside_the_fence_less_the_margin(
    north: float, east: float, fence: list[float], resolution: float
) -> None:
    (n0, n1), (e0, e1) = sorted(fence[:2]), sorted(fence[2:])
    g = RollingGrid(
        GridConfig(size_m=10.0, resolution_m=resolution, safety_margin_m=0.1, layers=["geofence"]),
        0.4,
        Geofence(n0, n1 + 0.25, e0, e1 + 0.25),
    )
    g.recentre(north, east)
    assert_fence_layer(g)


def assert_fence_layer(g: RollingGrid) -> None:
    """The window's occupancy is the centres outside the fence less the radius and margin."""
    n, e = g.centres()
    margin = 0.4 + 0.1  # the radius and the safety margin
    bounds = g.geofence
    assert bounds is not None
    outside_n = (n < bounds.north_min + margin) | (n > bounds.north_max - margin)
    outside_e = (e < bounds.east_min + margin) | (e > bounds.east_max - margin)
    np.testing.assert_array_equal(
        g.occupancy(g.footprints(Tracks.of([], 0.0)), 0.0),
        outside_n[:, None] | outside_e[None, :],
    )


@given(
    st.lists(st.tuples(st.floats(-20.0, 20.0), st.floats(-20.0, 20.0), st.booleans()), max_size=8)
)
def test_the_geofence_layer_follows_the_window_and_a_new_fence(
    moves: list[tuple[float, float, bool]],
) -> None:
    g = RollingGrid(
        GridConfig(size_m=10.0, resolution_m=0.25, safety_margin_m=0.1, layers=["geofence"]),
        0.4,
        Geofence(-6.0, 6.0, -3.0, 9.0),
    )
    for north, east, new_fence in moves:  # painted at each place, and again after moving
        if new_fence:
            g.geofence = Geofence(north - 4.0, north + 3.0, east - 8.0, east + 2.0)
        assert_fence_layer(g)
        g.recentre(north, east)
        assert_fence_layer(g)


def test_a_virtual_obstacle_stays_on_its_world_cell_and_is_gone_once_it_left_the_window() -> None:
    g = grid_at(0.0, 0.0)
    g.remember_virtual([g.to_cell(1.2, 2.3), g.to_cell(-4.9, 0.0)], now=5.0)
    g.recentre(1.0, 0.0)  # the second one's row leaves the window
    x, y = g.to_cell(1.2, 2.3)
    assert np.argwhere(g.virtual(6.0)).tolist() == [[y, x]]
    g.recentre(0.0, 0.0)  # back: the one that left does not come back with the window
    x, y = g.to_cell(1.2, 2.3)
    assert np.argwhere(g.virtual(6.0)).tolist() == [[y, x]]


def test_virtual_obstacles_are_set_on_a_copy_and_forgotten_after_their_decay() -> None:
    g = grid_at(0.0, 0.0, virtual_decay_s=2.0)
    occupancy = np.zeros((g.cells, g.cells), dtype=np.bool_)
    occupancy[3, 4] = True
    g.remember_virtual([(1, 2)], now=10.0)
    assert g.any_virtual(12.0)
    assert g.with_virtual(occupancy, 12.0)[2, 1]
    assert not g.any_virtual(12.5)
    np.testing.assert_array_equal(g.with_virtual(occupancy, 12.5), occupancy)
    assert g.with_virtual(occupancy, 12.5) is not occupancy  # the descent writes into it
    g.remember_virtual([(1, 2)], now=20.0)
    g.forget_virtual()
    assert not g.any_virtual(20.0)


@pytest.mark.parametrize(("north", "east"), [(0.1, 0.1), (-7.3, 12.9), (100.0, -50.2)])
def test_cells_and_world_points_agree(north: float, east: float) -> None:
    g = grid_at(north, east)
    cell = g.to_cell(north, east)
    assert g.inside(cell)
    n, e = g.to_world(cell)
    assert abs(n - north) <= g.resolution / 2
    assert abs(e - east) <= g.resolution / 2


def _one_track_by_definition(g: RollingGrid, t: TrackEstimate) -> np.ndarray:
    """The footprint of one track cell by cell, from its definition: the cell centre's offset
    from the nearest point of the sweep, inside the grown circle or the grown rounded box."""
    c = g.config
    sigma = math.sqrt(max(np.linalg.eigvalsh(t.covariance[:2, :2]).max(), 0.0))
    grow = g.radius + c.safety_margin_m + c.uncertainty_sigmas * sigma
    moving = math.hypot(*t.velocity_mps) > 0.1
    sweep = c.prediction_horizon_s if moving else 0.0
    dn, de = t.velocity_mps[0] * sweep, t.velocity_mps[1] * sweep
    n, e = g.centres()
    on, oe = n[:, None] - t.position_m[0], e[None, :] - t.position_m[1]
    length2 = dn * dn + de * de
    s = np.clip((on * dn + oe * de) / length2, 0, 1) if length2 else 0.0
    on, oe = on - s * dn, oe - s * de
    half_n = t.size_m[0] / 2 + grow
    if t.shape == "circle":
        return np.asarray(on**2 + oe**2 <= half_n**2)
    qn = np.maximum(np.abs(on) - t.size_m[0] / 2, 0.0)
    qe = np.maximum(np.abs(oe) - t.size_m[1] / 2, 0.0)
    return np.asarray(qn**2 + qe**2 <= grow**2 + 1e-12)


@st.composite
def tracks_near(draw: st.DrawFn) -> list[TrackEstimate]:
    out = []
    for i in range(draw(st.integers(1, 12))):
        coordinate = st.floats(-12.0, 12.0)
        speed = st.one_of(st.just(0.0), st.floats(-3.0, 3.0))
        sigma = draw(st.floats(0.0, 1.0))
        cov = np.diag([sigma**2, draw(st.floats(0.0, 1.0)) ** 2, 0.1, 0.1])
        cov[0, 1] = cov[1, 0] = draw(st.floats(-0.5, 0.5)) * math.sqrt(cov[0, 0] * cov[1, 1])
        size = (draw(st.floats(0.1, 20.0)), draw(st.floats(0.1, 6.0)))
        shape = draw(st.sampled_from(["circle", "box"]))
        out.append(
            TrackEstimate(
                i,
                (draw(coordinate), draw(coordinate)),
                (draw(speed), draw(speed)),
                cov,
                size,  # a circle's radius is half its first size, whatever its second says
                shape,
                True,
                1.0,
                3,
                ("s",),
                0.0,
            )
        )
    return out


@given(tracks_near())
def test_tracks_painted_together_are_each_tracks_footprint_by_definition(
    tracks: list[TrackEstimate],
) -> None:
    g = grid_at(0.3, -0.2, layers=["tracks"])
    expected = np.zeros((g.cells, g.cells), dtype=np.bool_)
    for t in tracks:
        expected |= _one_track_by_definition(g, t)
    disagree = g.occupancy(g.footprints(Tracks.of(tracks, 0.0)), 0.0) != expected
    assert disagree.sum() <= len(tracks)  # a cell centre exactly on a boundary may round apart


@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.6), st.floats(0.0, 1.5))
def test_points_are_inflated_as_a_dilation_by_the_disc(
    seed: int, density: float, margin: float
) -> None:
    g = grid_at(0.0, 0.0, layers=["points"], safety_margin_m=margin)
    rng = np.random.default_rng(seed)
    fresh = rng.random((g.cells, g.cells)) < density * rng.random()
    g.point_stamps = np.where(fresh, 0.0, -math.inf)
    inflate = (g.radius + margin) / g.resolution
    r = math.ceil(inflate)
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    disc = xx**2 + yy**2 <= inflate**2
    np.testing.assert_array_equal(
        g.occupancy(g.footprints(Tracks.of([], 0.0)), 0.0),
        ndimage.binary_dilation(fresh, structure=disc),
    )


@given(
    st.lists(st.floats(-10.0, 10.0) | st.just(-math.inf), min_size=16 * 16, max_size=16 * 16),
    st.floats(-10.0, 10.0),
)
def test_the_point_cells_in_force_are_the_stamps_younger_than_the_decay(
    stamps: list[float], now: float
) -> None:
    g = RollingGrid(GridConfig(size_m=4.0, resolution_m=0.25), 0.4)
    g.point_stamps[:] = np.array(stamps).reshape(16, 16)
    in_force = now - g.point_stamps <= g.config.point_decay_s
    np.testing.assert_array_equal(g.point_cells(now), np.array(np.nonzero(in_force)))


def test_a_virtual_obstacle_placed_again_is_in_force_until_its_latest_placing_decays() -> None:
    g = grid_at(0.0, 0.0, virtual_decay_s=2.0)
    g.remember_virtual([(1, 2), (3, 4)], now=10.0)
    g.remember_virtual([(1, 2)], now=11.0)
    assert np.argwhere(g.virtual(12.0)).tolist() == [[2, 1], [4, 3]]
    assert np.argwhere(g.virtual(12.5)).tolist() == [[2, 1]]  # (3, 4)'s only placing decayed
    assert np.argwhere(g.virtual(13.0)).tolist() == [[2, 1]]
    assert not g.any_virtual(13.5)
