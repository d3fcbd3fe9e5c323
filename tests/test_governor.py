"""The safety governor: every setpoint that leaves is finite and within the envelope."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.core.governor import GovernorConfig, govern
from companion.core.pipeline import free_distance_of, sample_distances
from companion.core.rolling_grid import GridConfig, RollingGrid
from companion.core.types import Evidence, Geofence, Setpoint, TrackEstimate, Tracks
from tests.test_rolling_grid import track

pytestmark = pytest.mark.own_clock

CONFIG = GovernorConfig(max_speed_mps=3.0, max_vertical_mps=1.0, max_accel_mps2=2.0)
FENCE = Geofence(-50.0, 50.0, -50.0, 50.0)
DT = 0.05


def open_space(n: float, e: float, dn: float, de: float) -> float:
    return math.inf


any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
vector = st.lists(st.floats(-100, 100), min_size=3, max_size=3).map(np.array)


@given(st.lists(any_float, min_size=7, max_size=7), vector, vector)
def test_no_setpoint_leaves_outside_the_limits(
    raw: list[float], position: np.ndarray, previous: np.ndarray
) -> None:
    previous = previous / max(1.0, float(np.linalg.norm(previous)))  # a sane last setpoint
    candidate = Setpoint(np.array(raw[:3]), np.array(raw[3:6]), raw[6])
    out = govern(candidate, position, previous, open_space, CONFIG, DT, FENCE).setpoint
    assert out.finite()
    assert math.hypot(out.velocity[0], out.velocity[1]) <= CONFIG.max_speed_mps + 1e-9
    assert abs(out.velocity[2]) <= CONFIG.max_vertical_mps + 1e-9
    if candidate.finite() and np.any(out.velocity):  # a brake to zero is exempt
        assert np.linalg.norm(out.velocity - previous) <= CONFIG.max_accel_mps2 * DT + 1e-9
    if FENCE.contains(position[0], position[1]):
        assert FENCE.contains(out.position[0], out.position[1])


def test_non_finite_input_brakes_where_the_vehicle_is() -> None:
    here = np.array([1.0, 2.0, -5.0])
    out = govern(
        Setpoint(np.array([np.nan, 0, 0]), np.zeros(3), 0.0),
        here,
        np.zeros(3),
        open_space,
        CONFIG,
        DT,
    )
    assert out.reasons == ("non_finite",)
    np.testing.assert_array_equal(out.setpoint.position, here)
    np.testing.assert_array_equal(out.setpoint.velocity, np.zeros(3))


@given(st.floats(0.0, 10.0), st.floats(0.1, 3.0))
def test_it_keeps_the_braking_distance_to_what_is_ahead(free: float, speed: float) -> None:
    here = np.array([0.0, 0.0, -5.0])
    going = Setpoint(here, np.array([speed, 0.0, 0.0]), 0.0)
    out = govern(going, here, going.velocity, lambda n, e, dn, de: free, CONFIG, DT)
    v = out.setpoint.velocity[0]
    assert v**2 / (2 * CONFIG.max_accel_mps2) <= max(free - CONFIG.braking_margin_m, 0.0) + 1e-9
    assert out.setpoint.position[0] == v * DT  # the target moves with the velocity, no further


def test_from_inside_two_merged_margins_a_step_towards_either_obstacle_is_refused() -> None:
    """Between two obstacles whose margins merge, the edge of the merged blob is nearer
    towards either obstacle than sideways: judged by the blob's depth, a step towards one
    looked outward (a fleet's vehicle walked into a tree so); judged by the obstacles'
    clearance, only the step away from both is allowed."""
    grid = RollingGrid(GridConfig(size_m=20.0), 0.4)
    grid.recentre(0.0, 0.0)
    tracks = [track(0.0, 0.8, size=0.4), track(0.0, -0.8, size=0.4)]
    occupancy = grid.occupancy(grid.footprints(Tracks.of(tracks, 0.0)), 0.0)
    x, y = grid.to_cell(0.1, 0.1)
    assert occupancy[y, x], "inside both margins"
    free = free_distance_of(grid, occupancy, 5.0, grid.footprints(Tracks.of(tracks, 0.0)), 0.0)
    assert free(0.1, 0.1, 0.0, 1.0) == 0.0  # towards the eastern one
    assert free(0.1, 0.1, 0.0, -1.0) == 0.0  # towards the western one
    assert free(0.1, 0.1, 1.0, 0.0) > 0.0  # away from both


def test_from_inside_a_movers_swept_margin_a_step_towards_its_path_is_refused() -> None:
    """A mover is painted along its sweep to the horizon: the clearance is to that sweep, not
    to where it is now (judged from its disc, 4 m away, the step looked free)."""
    grid = RollingGrid(GridConfig(size_m=20.0, prediction_horizon_s=2.0), 0.4)
    grid.recentre(0.0, 0.0)
    mover = [track(0.0, 4.0, (0.0, -2.0), size=0.4)]  # westward, swept to east = 0
    occupancy = grid.occupancy(grid.footprints(Tracks.of(mover, 0.0)), 0.0)
    x, y = grid.to_cell(0.5, 0.1)
    assert occupancy[y, x], "inside the sweep's margin"
    free = free_distance_of(grid, occupancy, 5.0, grid.footprints(Tracks.of(mover, 0.0)), 0.0)
    assert free(0.5, 0.1, -1.0, 0.0) == 0.0  # towards its path
    assert free(0.5, 0.1, 1.0, 0.0) > 0.0  # away from it


def test_from_inside_a_walls_margin_a_step_along_it_is_allowed_and_into_it_refused() -> None:
    """A 30 m wall: along it the distance to it does not change (the corridor's stall when a
    box was taken as its circumscribed circle)."""
    grid = RollingGrid(GridConfig(size_m=20.0), 0.4)
    grid.recentre(0.0, 0.0)
    wall = TrackEstimate(
        2,
        (5.0, 1.1),
        (0.0, 0.0),
        np.zeros((4, 4)),
        (30.0, 1.0),
        "box",
        True,
        1.0,
        5,
        ("lidar",),
        0.0,
    )
    occupancy = grid.occupancy(grid.footprints(Tracks.of([wall], 0.0)), 0.0)
    x, y = grid.to_cell(0.1, 0.1)
    assert occupancy[y, x], "inside the wall's margin"
    free = free_distance_of(grid, occupancy, 5.0, grid.footprints(Tracks.of([wall], 0.0)), 0.0)
    assert free(0.1, 0.1, 1.0, 0.0) > 0.0  # along it
    assert free(0.1, 0.1, 0.0, 1.0) == 0.0  # into it
    assert free(0.1, 0.1, 0.0, -1.0) > 0.0  # away from it


def test_inside_remembered_points_margin_a_step_along_them_is_allowed_and_into_them_refused() -> (
    None
):
    """A range sensor's wall of points 0.4 m east: along it allowed (no nearer), into it and
    diagonally into it refused, away allowed; the distances to the points are measured from
    the sampled cells alone (the window's whole transform was the tick's p99)."""
    grid = RollingGrid(GridConfig(size_m=20.0), 0.4)
    grid.recentre(0.0, 0.0)
    wall = tuple((n / 10, 0.6) for n in range(-80, 81))
    grid.remember_points([Evidence("lidar", 0.0, wall)])
    occupancy = grid.occupancy(grid.footprints(Tracks.of([], 0.0)), 0.0)
    x, y = grid.to_cell(0.1, 0.2)
    assert occupancy[y, x], "inside the points' margin"
    free = free_distance_of(grid, occupancy, 5.0, grid.footprints(Tracks.of([], 0.0)), 0.0)
    assert free(0.1, 0.2, 1.0, 0.0) > 0.0  # along it
    assert free(0.1, 0.2, 0.0, 1.0) == 0.0  # into it
    assert free(0.1, 0.2, math.sqrt(0.5), math.sqrt(0.5)) == 0.0  # into it, on the diagonal
    assert free(0.1, 0.2, 0.0, -1.0) > 0.0  # away from it


def test_inside_a_trees_margin_the_speed_stops_within_the_clearance_left() -> None:
    """Along a tree inside its margin a step is allowed, but one tick's allowance may be the
    next tick's refusal: the free distance is what is left before contact, so the governed
    speed stops short of the tree (forest-50's v016 was allowed 1.7 m/s 0.3 m from one)."""
    grid = RollingGrid(GridConfig(size_m=20.0), 0.4)
    grid.recentre(0.0, 0.0)
    tree = [track(0.0, 0.9, size=0.4)]  # its edge at east 0.7: 0.2 m beyond the radius
    occupancy = grid.occupancy(grid.footprints(Tracks.of(tree, 0.0)), 0.0)
    free = free_distance_of(grid, occupancy, 5.0, grid.footprints(Tracks.of(tree, 0.0)), 0.0)
    along = free(0.0, 0.1, 1.0, 0.0)
    assert 0.0 < along <= 0.6 - 0.4 + 1e-9
    governed = govern(
        Setpoint(np.array([5.0, 0.1, -2.0]), np.array([1.7, 0.0, 0.0]), 0.0),
        np.array([0.0, 0.1, -2.0]),
        np.array([1.7, 0.0, 0.0]),
        free,
        CONFIG,
        DT,
    )
    speed = float(np.hypot(*governed.setpoint.velocity[:2]))
    assert speed**2 / (2 * CONFIG.max_accel_mps2) <= 0.2 + 1e-9
    assert "braking_distance" in governed.reasons


def test_inside_a_neighbours_margin_the_way_ahead_stops_before_a_trees_margin() -> None:
    """Inside a neighbour's painted disc, moving away from it, towards a tree whose margin
    begins 0.5 m ahead: free ends before that margin, not at the two cells (0.75 m) a step
    away from the neighbour was once allowed (forest-50's v016 flew on at 1.7 m/s so)."""
    grid = RollingGrid(GridConfig(size_m=20.0, resolution_m=0.375), 0.4)
    grid.recentre(0.0, 0.0)
    neighbour = track(0.0, -0.85, size=0.8)._replace(sweep_m=(0.0, 0.0))
    tree = track(1.4, 0.0, size=0.4)  # painted to 0.7 beyond its edge at 1.2: from 0.5 ahead
    tracks = [neighbour, tree]
    occupancy = grid.occupancy(grid.footprints(Tracks.of(tracks, 0.0)), 0.0)
    x, y = grid.to_cell(0.0, 0.0)
    assert occupancy[y, x], "inside the neighbour's margin"
    free = free_distance_of(grid, occupancy, 5.0, grid.footprints(Tracks.of(tracks, 0.0)), 0.0)
    assert 0.0 < free(0.0, 0.0, 1.0, 0.0) < 0.5  # north: away from it, towards the tree
    assert free(0.0, 0.0, 0.0, -1.0) == 0.0  # towards the neighbour


@pytest.mark.parametrize("since_last_s", [0.025, 0.05])
def test_an_early_ticks_change_of_velocity_is_limited_over_the_time_since_the_last(
    since_last_s: float,
) -> None:
    """A report's early tick comes half a period after the last: the velocity may change by
    the acceleration limit over that half, not over a whole tick."""
    here = np.array([0.0, 0.0, -5.0])
    turn = Setpoint(here, np.array([0.0, 2.0, 0.0]), 0.0)
    cruise = np.array([2.0, 0.0, 0.0])
    out = govern(turn, here, cruise, open_space, CONFIG, DT, since_last_s=since_last_s)
    change = float(np.linalg.norm(out.setpoint.velocity - cruise))
    assert change == pytest.approx(CONFIG.max_accel_mps2 * since_last_s)
    assert "accel_limit" in out.reasons


@given(
    st.integers(0, 2**32 - 1),
    st.floats(-30.0, 30.0),
    st.floats(-30.0, 30.0),
    st.floats(0.0, 2 * math.pi),
    st.floats(0.5, 12.0),
)
def test_the_free_distance_ahead_is_the_first_occupied_sample_of_the_ray(
    seed: int, north: float, east: float, heading: float, reach: float
) -> None:
    """Outside the margins ``free`` is the distance to the sample, every half cell, before the
    first on an occupied cell (or past the window's edge): the compiled ray against the
    samples placed by ``RollingGrid.to_cells``."""
    grid = RollingGrid(GridConfig(size_m=20.0), 0.4)
    grid.recentre(north * 0.1, east * 0.1)
    occupancy = np.random.default_rng(seed).random((grid.cells, grid.cells)) < 0.02
    x, y = grid.to_cell(north, east)
    if grid.inside((x, y)):
        occupancy[y, x] = False
    dn, de = math.cos(heading), math.sin(heading)
    step = grid.resolution / 2
    distances = np.arange(step, reach + step, step)
    cx, cy, inside = grid.to_cells(np.column_stack((north + dn * distances, east + de * distances)))
    hit = np.zeros(len(distances), dtype=np.bool_)
    hit[inside] = occupancy[cy[inside], cx[inside]]
    first = int(np.argmax(hit)) if hit.any() else len(distances)
    expected = float(distances[first - 1]) if first > 0 else 0.0
    free = free_distance_of(grid, occupancy, reach, grid.footprints(Tracks.of([], 0.0)), 0.0)
    assert free(north, east, dn, de) == expected


def test_the_rays_samples_are_made_once_a_reach_and_cannot_be_written() -> None:
    """Every tick asks for the same samples while the limits are the same: the same arrays,
    read-only, shared; a new reach (``CA_MAX_SPD`` set in flight) gets its own."""
    distances, within = sample_distances(0.25, 2.5)
    assert sample_distances(0.25, 2.5)[0] is distances
    assert distances.tolist() == [0.125 * k for k in range(1, 21)]
    assert within.tolist() == [0.125, 0.25, 0.375, 0.5]
    with pytest.raises(ValueError, match="read-only"):
        distances[0] = 1.0
    assert sample_distances(0.25, 3.0)[0][-1] == 3.0
