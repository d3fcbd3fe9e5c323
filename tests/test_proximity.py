"""OBSTACLE_DISTANCE from the planning window: the right sector, the surface's distance."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.proximity import obstacle_distance_fields, obstacle_distances
from companion.core.scene import Window

pytestmark = pytest.mark.own_clock


def window_with(cells: list[tuple[int, int]]) -> Window:
    occupancy = np.zeros((40, 40), dtype=bool)
    for x, y in cells:
        occupancy[y, x] = True
    return Window((-20, -20), 0.25, occupancy, None, np.zeros_like(occupancy))


def test_an_obstacle_due_east_is_in_sector_18_at_its_surface_distance() -> None:
    # window cell (30, 20) is world cell (10, 0): its centre 2.625 m east, 0.125 m north
    distances = obstacle_distances(window_with([(30, 20)]), (0.125, 0.0), 0.7, 5.0)
    assert distances[18] == round((2.625 + 0.7) * 100)
    assert [i for i, d in enumerate(distances) if d <= 500] == [18]
    assert set(distances) - {distances[18]} == {501}  # max_distance + 1: nothing there


def test_the_fields_say_local_ned_and_the_windows_reach() -> None:
    fields = obstacle_distance_fields(window_with([]), (0.0, 0.0), 0.7, 123)
    assert (fields["frame"], fields["increment"], fields["max_distance"]) == (1, 5, 500)
    assert fields["distances"] == [501] * 72
