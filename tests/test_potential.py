"""The vectorised field equals the paper's per-obstacle formula; polygons; incremental updates."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.core.polygon import ConvexPolygon
from companion.core.potential import (
    FieldConfig,
    PotentialField,
    add_square,
    attraction,
    g_polygon,
    g_square,
    obstacle_distance,
    repulsion,
)

pytestmark = pytest.mark.own_clock

CONFIG = FieldConfig()


@st.composite
def square_maps(draw: st.DrawFn) -> tuple[tuple[int, int], list[tuple[tuple[float, float], int]]]:
    """A grid shape and 1..12 cell-aligned squares (centre, side), possibly overlapping."""
    height, width = draw(st.integers(2, 30)), draw(st.integers(2, 30))
    squares = []
    for _ in range(draw(st.integers(1, 12))):
        side = draw(st.integers(1, 5))
        x = draw(st.integers(0, width - 1))
        y = draw(st.integers(0, height - 1))
        squares.append(((x + side / 2, y + side / 2), side))
    return (height, width), squares


def painted(shape: tuple[int, int], squares: list[tuple[tuple[float, float], int]]) -> np.ndarray:
    """The occupancy of ``squares`` on a grid of ``shape``."""
    occupied = np.zeros(shape, dtype=np.bool_)
    for centre, side in squares:
        add_square(occupied, centre, side)
    return occupied


def direct_field(
    shape: tuple[int, int], squares: list[tuple[tuple[float, float], int]], goal: tuple[int, int]
) -> np.ndarray:
    """The textbook way: every cell, every obstacle, the paper's formula, then the max."""
    height, width = shape
    total = np.empty(shape)
    for y in range(height):
        for x in range(width):
            p0 = max(
                float(repulsion(g_square(float(x), float(y), c, s), CONFIG.p_max))
                for c, s in squares
            )
            total[y, x] = p0 + CONFIG.attraction_gain * np.hypot(x - goal[0], y - goal[1])
    return total


@given(square_maps(), st.data())
def test_distance_transform_field_equals_direct_formula(
    case: tuple[tuple[int, int], list[tuple[tuple[float, float], int]]], data: st.DataObject
) -> None:
    shape, squares = case
    goal = (data.draw(st.integers(0, shape[1] - 1)), data.draw(st.integers(0, shape[0] - 1)))
    occupied = painted(shape, squares)
    if not occupied.any():  # every square fell outside the grid
        return
    field = PotentialField.build(occupied, goal, CONFIG)
    np.testing.assert_allclose(field.total, direct_field(shape, squares, goal), rtol=1e-12)


def test_no_obstacle_means_no_repulsion() -> None:
    field = PotentialField.build(np.zeros((4, 6), dtype=np.bool_), (2, 1), CONFIG)
    assert np.all(field.repulsion == 0.0)
    np.testing.assert_array_equal(field.total, attraction((4, 6), (2, 1), 1.0))


@given(square_maps(), st.lists(st.tuples(st.integers(0, 29), st.integers(0, 29)), max_size=15))
def test_incremental_obstacles_equal_a_rebuild(
    case: tuple[tuple[int, int], list[tuple[tuple[float, float], int]]],
    extra: list[tuple[int, int]],
) -> None:
    shape, squares = case
    occupied = painted(shape, squares)
    field = PotentialField.build(occupied, (0, 0), CONFIG)
    for x, y in extra:
        if x < shape[1] and y < shape[0]:
            occupied[y, x] = True
            field.add_obstacle((x, y))
    rebuilt = PotentialField.build(occupied, (0, 0), CONFIG)
    np.testing.assert_array_equal(field.distance, rebuilt.distance)
    np.testing.assert_allclose(field.total, rebuilt.total, rtol=1e-15)


@given(square_maps())
def test_repulsion_is_highest_on_obstacles(
    case: tuple[tuple[int, int], list[tuple[tuple[float, float], int]]],
) -> None:
    shape, squares = case
    occupied = painted(shape, squares)
    field = PotentialField.build(occupied, (0, 0), CONFIG)
    rep = field.repulsion
    assert np.all(rep[occupied] == CONFIG.p_max)
    assert np.all(rep[~occupied] < CONFIG.p_max)
    # With the default p_max > 1.5 sqrt(2) C, every obstacle cell is above its free neighbours.
    height, width = shape
    for y, x in zip(*np.nonzero(occupied), strict=True):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                ny, nx = y + dy, x + dx
                if 0 <= ny < height and 0 <= nx < width and not occupied[ny, nx]:
                    assert field.total[y, x] > field.total[ny, nx]


def test_distance_is_manhattan_to_nearest_occupied_cell() -> None:
    occupied = np.zeros((5, 7), dtype=np.bool_)
    occupied[1, 1] = occupied[4, 6] = True
    d = obstacle_distance(occupied)
    assert d[0, 0] == 2
    assert d[3, 5] == 2
    assert d[2, 3] == 3


def test_misaligned_square_is_refused() -> None:
    with pytest.raises(ValueError, match="not aligned"):
        add_square(np.zeros((4, 4), dtype=np.bool_), (1.0, 1.0), 1.0)


@given(st.integers(2, 6), st.integers(0, 8), st.integers(0, 8))
def test_polygon_g_of_the_centre_hull_equals_the_square_formula(side: int, x: int, y: int) -> None:
    """The paper's ``+1`` terms at corner indices are the square of the obstacle's cell centres."""
    centre = (x + side / 2, y + side / 2)
    hull = ConvexPolygon.rectangle(x + 0.5, y + 0.5, x + side - 0.5, y + side - 0.5)
    xs, ys = np.meshgrid(np.arange(-3.0, 15.0), np.arange(-3.0, 15.0))
    np.testing.assert_allclose(
        g_polygon(xs + 0.5, ys + 0.5, hull), g_square(xs, ys, centre, float(side)), atol=1e-12
    )


TRIANGLE = ConvexPolygon.from_vertices([(5.0, 5.0), (7.0, 5.0), (6.0, 8.0)])


def test_polygon_g_is_zero_inside_and_positive_outside() -> None:
    assert float(g_polygon(6.0, 6.0, TRIANGLE)) == 0.0
    assert float(g_polygon(6.0, 4.0, TRIANGLE)) == pytest.approx(2.0)  # 1 m below the base
    assert float(g_polygon(0.0, 0.0, TRIANGLE)) > 0.0


def test_polygon_winding_does_not_matter() -> None:
    reverse = ConvexPolygon.from_vertices([(6.0, 8.0), (7.0, 5.0), (5.0, 5.0)])
    xs, ys = np.meshgrid(np.linspace(0, 10, 21), np.linspace(0, 10, 21))
    np.testing.assert_allclose(g_polygon(xs, ys, reverse), g_polygon(xs, ys, TRIANGLE))


@pytest.mark.parametrize(
    ("vertices", "message"),
    [
        ([(0, 0), (1, 1)], "at least 3"),
        ([(0, 0), (1, 1), (2, 2)], "no area"),
        ([(0, 0), (4, 0), (1, 1), (0, 4)], "not convex"),
        ([(0, 0), (1, float("nan")), (0, 1)], "finite"),
    ],
    ids=["two-vertices", "collinear", "concave", "nan"],
)
def test_bad_polygons_are_refused(vertices: list[tuple[float, float]], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ConvexPolygon.from_vertices(vertices)


@given(
    st.lists(
        st.tuples(st.floats(-2, 12, allow_nan=False), st.floats(-2, 12, allow_nan=False)),
        min_size=3,
        max_size=8,
    ),
    st.sampled_from([0.5, 1.0, 1.5]),
)
def test_rasterised_cells_are_exactly_those_the_polygon_overlaps(
    points: list[tuple[float, float]], resolution: float
) -> None:
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(np.array(points))
    except QhullError:
        return
    if hull.volume < 1e-3:
        return
    polygon = ConvexPolygon.from_vertices(np.array(points)[hull.vertices].tolist())
    shape = (8, 9)
    origin = (-1.0, 0.5)
    cells = polygon.cells(shape, resolution, origin)
    # Dense samples strictly inside each cell: a sample inside the polygon proves overlap.
    fine = (np.arange(1, 40) / 40.0) * resolution
    for j in range(shape[0]):
        for i in range(shape[1]):
            sx, sy = np.meshgrid(
                origin[0] + i * resolution + fine, origin[1] + j * resolution + fine
            )
            hit = bool(np.any(np.all(polygon.face_functions(sx, sy) < 0, axis=0)))
            if hit:
                assert cells[j, i], (i, j)
            elif cells[j, i]:
                # Marked without a sample hit: the overlap must be thinner than the sampling.
                gap = polygon.face_functions(sx, sy).max(axis=0).min()
                assert gap < resolution / 20, (i, j, gap)


def test_square_polygon_rasterises_like_a_painted_square() -> None:
    square = ConvexPolygon.rectangle(2.0, 1.0, 5.0, 4.0)
    painted = np.zeros((6, 7), dtype=np.bool_)
    add_square(painted, (3.5, 2.5), 3.0)
    np.testing.assert_array_equal(square.cells((6, 7)), painted)


@given(st.integers(1, 12), st.integers(1, 12), st.data())
def test_distance_is_the_nearest_occupied_cell_by_brute_force(
    height: int, width: int, data: st.DataObject
) -> None:
    cells = data.draw(st.lists(st.booleans(), min_size=height * width, max_size=height * width))
    occupied = np.array(cells, dtype=np.bool_).reshape(height, width)
    ys, xs = np.nonzero(occupied)
    rows, columns = np.indices((height, width))
    expected = np.full((height, width), np.inf)
    for y, x in zip(ys, xs, strict=True):
        expected = np.minimum(expected, np.abs(rows - y) + np.abs(columns - x))
    np.testing.assert_array_equal(obstacle_distance(occupied), expected)
