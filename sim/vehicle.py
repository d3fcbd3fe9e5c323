"""A point-mass multicopter in the local NED frame with a PX4-like cascaded response.

A P position loop feeds a P velocity loop (PX4's multicopter position controller, simplified):
``v_cmd = v_ff + K_p (p_sp - p)``, limited to the horizontal and vertical speed limits, then
``a = K_v (v_cmd - v)`` limited to the acceleration limit; yaw turns towards its setpoint at no
more than the yaw-rate limit. Fixed step, no randomness: the same inputs give the same flight.
The ground is ``down = 0``; the vehicle cannot go below it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from companion.core.compiled import compiled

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

    @functools.cached_property
    def vector(self) -> npt.NDArray[np.float64]:
        """``K_p``, the speed, climb and descent limits, ``K_v`` and the acceleration limit, as
        the compiled step takes them."""
        return np.array(
            [
                self.position_gain,
                self.max_speed_mps,
                self.max_climb_mps,
                self.max_descent_mps,
                self.velocity_gain,
                self.max_accel_mps2,
            ]
        )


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


def step(state: State, setpoint: Setpoint, limits: Limits, dt: float) -> State:
    """Advance ``dt`` seconds following ``setpoint``."""
    moved = _moved(
        state.position,
        state.velocity,
        setpoint.position is not None,
        _STILL if setpoint.position is None else setpoint.position,
        setpoint.velocity is not None,
        _STILL if setpoint.velocity is None else setpoint.velocity,
        limits.vector,
        dt,
    )
    yaw = state.yaw
    if setpoint.yaw is not None:
        error = math.remainder(setpoint.yaw - yaw, math.tau)
        turn = max(-limits.max_yaw_rate_rps * dt, min(limits.max_yaw_rate_rps * dt, error))
        yaw = math.remainder(yaw + turn, math.tau)
    return State(moved[0], moved[1], yaw, moved[2])


_STILL = np.zeros(3)
"""What the compiled step is given for a setpoint's missing part (it reads none of it)."""


@compiled(
    "float64[:, ::1](float64[::1], float64[::1], boolean, float64[::1], boolean, float64[::1], "
    "float64[::1], float64)"
)
def _moved(
    p: Vector3,
    v: Vector3,
    has_position: bool,
    target: Vector3,
    has_velocity: bool,
    feed_forward: Vector3,
    limits: Vector3,
    dt: float,
) -> npt.NDArray[np.float64]:
    """Position, velocity and acceleration after ``dt``, the rows of one array:
    ``v_cmd = v_ff + K_p (p_sp - p)`` within the speed limits (up is negative down),
    ``a = K_v (v_cmd - v)`` within the acceleration limit, the ground at ``down = 0``. Compiled,
    100 steps a second: the whole step 9.1 -> 4.1 us against Python floats, with the same bits
    as numpy's ``hypot`` and ``norm`` gave (190 000 random cases); one array returned, not
    three (each is boxed on the way out): the flights' physics step 32.4 -> 28.4 us.
    ``limits`` is :attr:`Limits.vector`."""
    kp, max_speed, max_climb, max_descent, kv, max_accel = limits
    n, e, d = 0.0, 0.0, 0.0
    if has_velocity:
        n, e, d = feed_forward[0], feed_forward[1], feed_forward[2]
    if has_position:
        n, e, d = (
            n + kp * (target[0] - p[0]),
            e + kp * (target[1] - p[1]),
            d + kp * (target[2] - p[2]),
        )
    norm = math.hypot(n, e)
    if norm > max_speed:
        n, e = n * (max_speed / norm), e * (max_speed / norm)
    d = min(max(d, -max_climb), max_descent)
    out = np.empty((3, 3))
    position, moved, a = out[0], out[1], out[2]
    a[0], a[1], a[2] = kv * (n - v[0]), kv * (e - v[1]), kv * (d - v[2])
    length = math.sqrt(np.dot(a, a))
    if length > max_accel:
        a *= max_accel / length
    for i in range(3):
        moved[i] = v[i] + a[i] * dt
        position[i] = p[i] + 0.5 * (v[i] + moved[i]) * dt
    if position[2] > 0.0:  # on the ground
        position[2] = 0.0
        moved[2] = min(moved[2], 0.0)
    return out
