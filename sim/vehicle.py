"""A point-mass multicopter in the local NED frame with a PX4-like cascaded response.

A P position loop feeds a P velocity loop (PX4's multicopter position controller, simplified):
``v_cmd = v_ff + K_p (p_sp - p)``, limited to the horizontal and vertical speed limits, then
``a = K_v (v_cmd - v)`` limited to the acceleration limit; yaw turns towards its setpoint at no
more than the yaw-rate limit. Fixed step, no randomness: the same inputs give the same flight.
The ground is ``down = 0``; the vehicle cannot go below it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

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


def _clip_norm(v: npt.NDArray[np.float64], limit: float) -> npt.NDArray[np.float64]:
    norm = float(np.hypot(v[0], v[1]))
    return v * (limit / norm) if norm > limit else v


def commanded_velocity(state: State, setpoint: Setpoint, limits: Limits) -> Vector3:
    """``v_ff + K_p (p_sp - p)`` within the speed limits (up is negative down)."""
    command = np.zeros(3) if setpoint.velocity is None else setpoint.velocity.astype(np.float64)
    if setpoint.position is not None:
        command = command + limits.position_gain * (setpoint.position - state.position)
    command[:2] = _clip_norm(command[:2], limits.max_speed_mps)
    command[2] = min(max(command[2], -limits.max_climb_mps), limits.max_descent_mps)
    return command


def step(state: State, setpoint: Setpoint, limits: Limits, dt: float) -> State:
    """Advance ``dt`` seconds following ``setpoint``."""
    accel = limits.velocity_gain * (commanded_velocity(state, setpoint, limits) - state.velocity)
    norm = float(np.linalg.norm(accel))
    if norm > limits.max_accel_mps2:
        accel *= limits.max_accel_mps2 / norm
    velocity = state.velocity + accel * dt
    position = state.position + 0.5 * (state.velocity + velocity) * dt
    if position[2] > 0.0:  # on the ground
        position[2] = 0.0
        velocity[2] = min(velocity[2], 0.0)
    yaw = state.yaw
    if setpoint.yaw is not None:
        error = math.remainder(setpoint.yaw - yaw, math.tau)
        turn = max(-limits.max_yaw_rate_rps * dt, min(limits.max_yaw_rate_rps * dt, error))
        yaw = math.remainder(yaw + turn, math.tau)
    return replace(state, position=position, velocity=velocity, yaw=yaw, acceleration=accel)
