"""A point-mass multicopter in the local NED frame with a PX4-like cascaded response.

A P position loop feeds a P velocity loop (PX4's multicopter position controller, simplified):
``v_cmd = v_ff + K_p (p_sp - p)``, limited to the horizontal and vertical speed limits, then
``a = K_v (v_cmd - v)`` limited to the acceleration limit; yaw turns towards its setpoint at no
more than the yaw-rate limit. Fixed step, no randomness: the same inputs give the same flight.
The ground is ``down = 0``; the vehicle cannot go below it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

Vector3 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Limits:
    """What the vehicle can do."""

    max_speed_mps: float = 3.0
    """Horizontal speed [m/s]."""
    max_climb_mps: float = 2.0
    max_descent_mps: float = 1.0
    max_accel_mps2: float = 3.0
    max_yaw_rate_rps: float = math.radians(90.0)
    position_gain: float = 1.0
    """K_p [1/s]."""
    velocity_gain: float = 3.0
    """K_v [1/s]."""


@dataclass(frozen=True)
class Setpoint:
    """What to follow: a position, a velocity, or a position with velocity feed-forward."""

    position: Vector3 | None = None
    velocity: Vector3 | None = None
    yaw: float | None = None


@dataclass(frozen=True)
class State:
    """Truth: where the vehicle is and how it moves."""

    position: Vector3
    velocity: Vector3
    yaw: float = 0.0
    acceleration: Vector3 = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def at(cls, north: float, east: float, down: float = 0.0, yaw: float = 0.0) -> State:
        return cls(np.array([north, east, down]), np.zeros(3), yaw, np.zeros(3))


def commanded_velocity(
    position: list[float], setpoint: Setpoint, limits: Limits
) -> tuple[float, float, float]:
    """``v_ff + K_p (p_sp - p)`` within the speed limits (up is negative down). In plain
    floats, with numpy's operations in numpy's order: the same bits, at half the time of
    numpy's calls on 3-vectors (100 steps a second)."""
    n, e, d = (0.0, 0.0, 0.0) if setpoint.velocity is None else setpoint.velocity.tolist()
    if setpoint.position is not None:
        k = limits.position_gain
        sn, se, sd = setpoint.position.tolist()
        n, e, d = n + k * (sn - position[0]), e + k * (se - position[1]), d + k * (sd - position[2])
    norm = float(np.hypot(n, e))  # numpy's hypot: math.hypot rounds differently
    if norm > limits.max_speed_mps:
        n, e = n * (limits.max_speed_mps / norm), e * (limits.max_speed_mps / norm)
    return n, e, min(max(d, -limits.max_climb_mps), limits.max_descent_mps)


def step(state: State, setpoint: Setpoint, limits: Limits, dt: float) -> State:
    """Advance ``dt`` seconds following ``setpoint``."""
    position = state.position.tolist()
    velocity = state.velocity.tolist()
    command = commanded_velocity(position, setpoint, limits)
    k = limits.velocity_gain
    accel = np.array([k * (c - v) for c, v in zip(command, velocity, strict=True)])
    norm = math.sqrt(float(accel.dot(accel)))  # as np.linalg.norm sums: to the last bit
    if norm > limits.max_accel_mps2:
        accel *= limits.max_accel_mps2 / norm
    a = accel.tolist()
    moved = [v + a_i * dt for v, a_i in zip(velocity, a, strict=True)]
    position = [p + 0.5 * (v + w) * dt for p, v, w in zip(position, velocity, moved, strict=True)]
    if position[2] > 0.0:  # on the ground
        position[2] = 0.0
        moved[2] = min(moved[2], 0.0)
    yaw = state.yaw
    if setpoint.yaw is not None:
        error = math.remainder(setpoint.yaw - yaw, math.tau)
        turn = max(-limits.max_yaw_rate_rps * dt, min(limits.max_yaw_rate_rps * dt, error))
        yaw = math.remainder(yaw + turn, math.tau)
    return State(np.array(position), np.array(moved), yaw, accel)
