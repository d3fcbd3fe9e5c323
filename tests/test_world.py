"""Exact clearance and collisions on boxes, cylinders, polygons and map cells."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import sim.world
from companion.core.polygon import ConvexPolygon
from sim.world import Box, CellMap, Cylinder, Polygon, World

pytestmark = pytest.mark.own_clock

BOX = Box(center=(10.0, 0.0), size=(2.0, 4.0))  # north 9..11, east -2..2
CYLINDER = Cylinder(center=(0.0, 5.0), radius=1.0, velocity=(1.0, 0.0))
TRIANGLE = Polygon(ConvexPolygon.from_vertices([(5.0, 5.0), (7.0, 5.0), (6.0, 8.0)]))


@pytest.mark.parametrize(
    ("point", "expected"),
    [((10.0, 5.0), 3.0), ((14.0, 6.0), 5.0), ((10.0, 0.0), -1.0), ((10.5, 1.8), -0.2)],
    ids=["beside", "corner", "centre", "inside-near-edge"],
)
def test_box_distance_is_exact(point: tuple[float, float], expected: float) -> None:
    assert BOX.distance(point, 0.0) == pytest.approx(expected)


def test_moving_cylinder_distance_follows_its_centre() -> None:
    assert CYLINDER.distance((0.0, 8.0), 0.0) == pytest.approx(2.0)
    assert CYLINDER.distance((4.0, 8.0), 4.0) == pytest.approx(2.0)  # moved 4 m north
    assert CYLINDER.distance((0.0, 5.0), 0.0) == pytest.approx(-1.0)


def test_polygon_distance_is_exact() -> None:
    assert TRIANGLE.distance((6.0, 4.0), 0.0) == pytest.approx(1.0)  # below the base
    assert TRIANGLE.distance((8.0, 5.0), 0.0) == pytest.approx(1.0)  # beyond a vertex
    assert TRIANGLE.distance((6.0, 5.5), 0.0) == pytest.approx(-0.5)  # inside, near the base


@given(st.floats(-5, 15), st.floats(-5, 15))
def test_polygon_distance_matches_dense_sampling(n: float, e: float) -> None:
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    v = TRIANGLE.vertices
    boundary = np.vstack([v[i] + t * (v[(i + 1) % 3] - v[i]) for i in range(3)])
    brute = float(np.min(np.hypot(*(boundary - (n, e)).T)))
    d = TRIANGLE.distance((n, e), 0.0)
    assert abs(abs(d) - brute) < 2e-3


@given(
    st.integers(0, 2**32 - 1),
    st.floats(0.3, 2.5),
    st.lists(st.tuples(st.floats(-40, 40), st.floats(-40, 40)), min_size=1, max_size=20),
    st.booleans(),
)
def test_cell_map_distance_is_numpys_over_the_surface_cells_bit_for_bit(
    seed: int, resolution: float, points: list[tuple[float, float]], on_edges: bool
) -> None:
    """The rings' search finds the very float the brute force over every surface cell finds,
    as ``nearer_than`` measures an edge (its test compares the two exactly), and inside a cell
    numpy's depth to its nearest side; on the cells' edges and corners too."""
    rng = np.random.default_rng(seed)
    blocked = rng.random((int(rng.integers(1, 12)), int(rng.integers(1, 12)))) < rng.random()
    cells = CellMap(blocked, resolution)
    p = np.array(points)
    if on_edges:
        p = np.round(p / resolution) * resolution
    c = cells._centres
    q = np.abs(c[None, :, :] - p[:, None, :]) - resolution / 2
    outside = np.hypot(np.maximum(q[..., 0], 0.0), np.maximum(q[..., 1], 0.0)).min(
        axis=-1, initial=math.inf
    )
    within = (np.abs(np.mod(p, resolution) - resolution / 2) - resolution / 2).max(axis=-1)
    expected = np.where(cells.occupied(p), within, outside)
    assert np.array_equal(cells.distance(p), expected)


@given(st.integers(0, 2**32 - 1), st.booleans())
def test_a_worlds_distances_are_each_shapes_own_float_for_float(seed: int, whole: bool) -> None:
    """The discs' and boxes' kernel gives what each shape's own ``distance`` gives, moving ones
    at each point's own time (the judge's 50 steps) or at one time (a scan), polygons beside."""
    rng = np.random.default_rng(seed)
    shapes: list[Box | Cylinder | Polygon] = [TRIANGLE]
    for n, e, a, b, vn, ve in rng.uniform((-9, -9, 0.1, 0.1, -2, -2), (9, 9, 4, 4, 2, 2), (4, 6)):
        if whole:  # a scenario file's integers
            n, e, a, b = float(round(n)), float(round(e)), float(round(a) + 1), float(round(b))
        shapes += [Box((n, e), (a, b), (vn, ve)), Cylinder((e, n), a / 2, (ve, 0.0))]
    world = World(tuple(shapes))
    points = rng.uniform(-12, 12, (int(rng.integers(1, 30)), 2))
    times = rng.uniform(0, 5, len(points))
    each = [[s.distance(p, float(t)) for s in shapes] for p, t in zip(points, times, strict=True)]
    assert np.array_equal(world.shape_distances(points, times), np.array(each))
    one = np.array([[s.distance(p, 1.5) for s in shapes] for p in points])
    assert np.array_equal(world.shape_distances(points, 1.5), one)
    assert np.array_equal(world.shape_distances(points[0], 1.5), one[0])


def test_world_clearance_and_collision_use_the_vehicle_radius() -> None:
    world = World((BOX, CYLINDER))
    assert world.clearance((10.0, 3.0), 0.0) == pytest.approx(1.0)
    assert not world.collides((10.0, 3.0), 0.4, 0.0)
    assert world.collides((10.0, 2.3), 0.4, 0.0)
    assert world.clearance((100.0, 100.0), 0.0) == pytest.approx(
        math.hypot(100.0 - 11.0, 100.0 - 2.0)
    )


@given(
    st.integers(0, 2**32 - 1),
    st.floats(0.05, 2.0),
    st.floats(0.1, 1.0),
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
    st.booleans(),
)
def test_the_configuration_space_on_a_grid_is_the_clearance_below_the_radius(
    seed: int, radius: float, spacing: float, north0: float, east0: float, with_cells: bool
) -> None:
    """``World.nearer_than``, each obstacle measured only around itself, blocks exactly the
    points whose clearance is under the radius: boxes, discs, a polygon and map cells."""
    rng = np.random.default_rng(seed)
    shapes: list[Box | Cylinder | Polygon] = [TRIANGLE]
    for n, e, a, b in rng.uniform((0.0, 0.0, 0.2, 0.2), (12.0, 12.0, 3.0, 3.0), (4, 4)):
        shapes += [Box((n, e), (a, b)), Cylinder((e, n), a / 2)]
    blocked = rng.random((int(rng.integers(1, 9)), int(rng.integers(1, 9)))) < 0.4
    cells = CellMap(blocked, float(rng.uniform(0.5, 2.0))) if with_cells else None
    world = World(tuple(shapes), cells)
    north = north0 + spacing * np.arange(int(rng.integers(1, 60)))
    east = east0 + spacing * np.arange(int(rng.integers(1, 60)))
    points = np.stack(np.meshgrid(north, east, indexing="ij"), -1)
    expected = world.clearances(points, 0.0) < radius
    assert np.array_equal(world.nearer_than(north, east, radius), expected)


def test_map_cells_measured_a_few_at_a_time_block_the_same_points(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    blocked = np.random.default_rng(1).random((20, 20)) < 0.3
    world = World(cells=CellMap(blocked, 1.0))
    north = east = np.arange(-2.0, 22.0, 0.25)
    whole = world.nearer_than(north, east, 0.4)
    monkeypatch.setattr(sim.world, "CHUNK_DISTANCES", 1)  # one cell at a time
    assert np.array_equal(world.nearer_than(north, east, 0.4), whole)


@given(st.floats(-3, 12), st.floats(-3, 12), st.floats(0, 8))
def test_surface_points_within_a_range_are_those_hypot_puts_there_in_order(
    n: float, e: float, range_m: float
) -> None:
    cells = CellMap(np.random.default_rng(2).random((10, 10)) < 0.3, 1.0)
    everywhere = cells.surface_points
    expected = everywhere[np.hypot(everywhere[:, 0] - n, everywhere[:, 1] - e) <= range_m]
    assert np.array_equal(cells.surface_points_within((n, e), range_m), expected)


def test_a_surface_point_exactly_at_the_range_is_within_it() -> None:
    cells = CellMap(np.array([[True]]), 1.0)
    point = cells.surface_points[0]
    at = (float(point[0]) + 3.0, float(point[1]) + 4.0)
    assert point.tolist() in cells.surface_points_within(at, 5.0).tolist()
