"""The obstacles around the vehicle as MAVLink's ``OBSTACLE_DISTANCE``: 72 sectors of 5 degrees,
clockwise from north (``MAV_FRAME_LOCAL_NED``), so QGroundControl draws them and PX4's collision
prevention can use them.

Each sector holds the distance from the vehicle to the nearest occupied cell of the planning
window in it, plus the inflation the window paints obstacles with (the vehicle's radius and the
safety margin): the distance to the obstacle's surface, within a cell. ``max_distance + 1`` says
nothing is there, as the message's definition asks.
"""

from __future__ import annotations

import math

import numpy as np

from companion.core.scene import Window

SECTORS = 72
INCREMENT_DEG = 5
MIN_CM = 20


def obstacle_distances(
    window: Window, position: tuple[float, float], inflation_m: float, max_m: float
) -> list[int]:
    """The 72 distances [cm]; ``max_m * 100 + 1`` where no obstacle lies within ``max_m``."""
    nothing = round(max_m * 100) + 1
    out = np.full(SECTORS, nothing, dtype=np.int64)
    ys, xs = np.nonzero(window.occupancy)
    if len(xs) == 0:
        return out.tolist()
    corner_n, corner_e = window.corner_m()
    r = window.resolution_m
    dn = corner_n + (ys + 0.5) * r - position[0]
    de = corner_e + (xs + 0.5) * r - position[1]
    distance = np.hypot(dn, de) + inflation_m
    bearing = np.mod(np.degrees(np.arctan2(de, dn)), 360.0)
    sector = np.minimum((bearing // INCREMENT_DEG).astype(np.int64), SECTORS - 1)
    near = distance <= max_m
    centimetres = np.maximum(np.round(distance[near] * 100), MIN_CM).astype(np.int64)
    np.minimum.at(out, sector[near], centimetres)
    return out.tolist()


def obstacle_distance_fields(
    window: Window,
    position: tuple[float, float],
    inflation_m: float,
    time_usec: int,
) -> dict[str, object]:
    """The message's fields, for MAVSDK's ``mavlink_direct`` (its JSON)."""
    max_m = window.occupancy.shape[0] * window.resolution_m / 2  # the window's half side
    return {
        "time_usec": time_usec,
        "sensor_type": 4,  # MAV_DISTANCE_SENSOR_UNKNOWN: fused from every source
        "distances": obstacle_distances(window, position, inflation_m, max_m),
        "increment": INCREMENT_DEG,
        "min_distance": MIN_CM,
        "max_distance": round(max_m * 100),
        "increment_f": 0.0,
        "angle_offset": 0.0,
        "frame": 1,  # MAV_FRAME_LOCAL_NED: sector 0 points north
    }


def nearest_m(distances: list[int], max_distance_cm: int) -> float:
    """The nearest obstacle a message reports [m] (``inf`` if none)."""
    real = [d for d in distances if d <= max_distance_cm]
    return min(real) / 100 if real else math.inf
