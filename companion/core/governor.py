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
from companion.core.types import Geofence, Setpoint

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
    limit over ``since_last_s`` (default ``dt``): a report's early tick comes sooner. In Python
    floats, the numbers numpy's three-element arrays gave (its dispatch was most of the time)."""
    fallback_yaw = candidate.yaw if math.isfinite(candidate.yaw) else 0.0
    here = position.tolist()
    north, east = here[0], here[1]
    position_finite = all(map(math.isfinite, here))
    if not candidate.finite() or not position_finite:
        safe_position = position if position_finite else np.zeros(3)
        return Governed(Setpoint.brake(safe_position, fallback_yaw), ("non_finite",))
    reasons: list[str] = []
    tn, te, td = candidate.position.tolist()
    vn, ve, vd = candidate.velocity.tolist()
    if geofence is not None and not geofence.contains(tn, te):
        tn, te = geofence.clamp(tn, te)
        reasons.append("geofence")
    if geofence is not None and not geofence.contains(north + vn * dt, east + ve * dt):
        vn = ve = 0.0
        reasons.append("geofence")
    speed = math.hypot(vn, ve)
    if speed > config.max_speed_mps:
        scale = config.max_speed_mps / speed
        vn, ve = vn * scale, ve * scale
        reasons.append("speed_limit")
    if abs(vd) > config.max_vertical_mps:
        vd = math.copysign(config.max_vertical_mps, vd)
        reasons.append("speed_limit")
    pn, pe, pd = previous_velocity.tolist()
    cn, ce, cd = vn - pn, ve - pe, vd - pd
    step = math.sqrt(cn * cn + ce * ce + cd * cd)
    braking = not (vn or ve or vd)  # a stop is never rate-limited: stopping is always allowed
    interval = dt if since_last_s is None else since_last_s
    if step > config.max_accel_mps2 * interval and not braking:
        scale = config.max_accel_mps2 * interval / step
        vn, ve, vd = pn + cn * scale, pe + ce * scale, pd + cd * scale
        reasons.append("accel_limit")
    speed = math.hypot(vn, ve)
    if speed > 1e-6:
        ahead = free_distance(north, east, vn / speed, ve / speed)
        allowed = math.sqrt(2.0 * config.max_accel_mps2 * max(ahead - config.braking_margin_m, 0))
        if speed > allowed:
            scale = allowed / speed
            vn, ve = vn * scale, ve * scale
            reasons.append("braking_distance")
        tn, te = north + vn * dt, east + ve * dt
    return Governed(
        Setpoint(np.array([tn, te, td]), np.array([vn, ve, vd]), candidate.yaw),
        tuple(dict.fromkeys(reasons)),
    )
