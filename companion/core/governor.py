"""The safety governor: whatever the planner asks, the setpoint that leaves is safe.

Independent of the planner, in this order, each step adding its reason code when it acts:
finite numbers (else ``non_finite``: brake), inside the geofence (``geofence``), horizontal speed
within the limit (``speed_limit``), the change from the last setpoint within the acceleration
limit over the time since it, at most a tick (``accel_limit``; a brake to zero is not limited),
and stopping before the nearest occupied cell ahead: ``|v| <= sqrt(2 a (d - margin))`` with
``d`` the free distance along the direction of travel (``braking_distance``). A brake setpoint
holds the current position with zero velocity.

The autopilot follows ``v_ff + K_p (p_sp - p)``, so a position target far ahead would drive the
vehicle past any velocity cap: when the vehicle is to move, the horizontal target is placed one
tick ahead along the governed velocity, and the velocity does the work. Deceleration demanded by
``braking_distance`` may exceed the acceleration limit: stopping short of an obstacle comes first.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from pydantic import Field

from companion.core.section import Section
from companion.core.types import Geofence, Setpoint, all_finite

Vector3 = npt.NDArray[np.float64]


class GovernorConfig(Section):
    """The envelope every setpoint stays in."""

    max_speed_mps: float = Field(3.0, gt=0, le=30, description="horizontal speed limit [m/s]")
    max_vertical_mps: float = Field(1.0, gt=0, le=10, description="vertical speed limit [m/s]")
    max_accel_mps2: float = Field(2.0, gt=0, le=20, description="acceleration limit [m/s^2]")
    braking_margin_m: float = Field(
        0.0,
        ge=0,
        le=10,
        description="distance kept when stopped before the occupancy, which is already inflated "
        "by the vehicle radius and the grid's safety margin [m]",
    )


@dataclass(frozen=True)
class Governed:
    setpoint: Setpoint
    reasons: tuple[str, ...] = field(default_factory=tuple)


FreeDistance = Callable[[float, float, float, float], float]
"""``free(north, east, heading_n, heading_e)``: metres free along that unit direction."""


def govern(
    candidate: Setpoint,
    position: Vector3,
    previous_velocity: Vector3,
    free_distance: FreeDistance,
    config: GovernorConfig,
    dt: float,
    geofence: Geofence | None = None,
    since_last_s: float | None = None,
) -> Governed:
    """Shape ``candidate`` into a safe setpoint, from the vehicle at ``position``, one tick
    (``dt``) ahead; the velocity changes from the last setpoint's by at most the acceleration
    limit over ``since_last_s`` (default ``dt``): a report's early tick comes sooner."""
    fallback_yaw = candidate.yaw if math.isfinite(candidate.yaw) else 0.0
    position_finite = all_finite(position)
    if not candidate.finite() or not position_finite:
        safe_position = position if position_finite else np.zeros(3)
        return Governed(Setpoint.brake(safe_position, fallback_yaw), ("non_finite",))
    reasons: list[str] = []
    target = candidate.position.copy()
    velocity = candidate.velocity.copy()
    if geofence is not None and not geofence.contains(target[0], target[1]):
        target[0], target[1] = geofence.clamp(target[0], target[1])
        reasons.append("geofence")
    if geofence is not None and not geofence.contains(
        position[0] + velocity[0] * dt, position[1] + velocity[1] * dt
    ):
        velocity[:2] = 0.0
        reasons.append("geofence")
    speed = math.hypot(velocity[0], velocity[1])
    if speed > config.max_speed_mps:
        velocity[:2] *= config.max_speed_mps / speed
        reasons.append("speed_limit")
    if abs(velocity[2]) > config.max_vertical_mps:
        velocity[2] = math.copysign(config.max_vertical_mps, velocity[2])
        reasons.append("speed_limit")
    change = velocity - previous_velocity
    step = math.sqrt(float(change.dot(change)))  # np.linalg.norm's sum, without its dispatch
    braking = not velocity.any()  # a stop is never rate-limited: stopping is always allowed
    interval = dt if since_last_s is None else since_last_s
    if step > config.max_accel_mps2 * interval and not braking:
        velocity = previous_velocity + change * (config.max_accel_mps2 * interval / step)
        reasons.append("accel_limit")
    speed = math.hypot(velocity[0], velocity[1])
    if speed > 1e-6:
        ahead = free_distance(position[0], position[1], velocity[0] / speed, velocity[1] / speed)
        allowed = math.sqrt(2.0 * config.max_accel_mps2 * max(ahead - config.braking_margin_m, 0))
        if speed > allowed:
            velocity[:2] *= allowed / speed
            reasons.append("braking_distance")
        target[:2] = position[:2] + velocity[:2] * dt
    return Governed(Setpoint(target, velocity, candidate.yaw), tuple(dict.fromkeys(reasons)))
