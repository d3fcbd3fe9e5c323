"""The point-mass vehicle: converges, respects its limits, repeats exactly."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.vehicle import Limits, Setpoint, State, step

pytestmark = pytest.mark.own_clock

LIMITS = Limits(max_speed_mps=3.0, max_climb_mps=2.0, max_descent_mps=1.0, max_accel_mps2=3.0)
DT = 0.01


def fly(setpoint: Setpoint, seconds: float, state: State | None = None) -> list[State]:
    states = [state or State.at(0.0, 0.0, -5.0)]
    for _ in range(round(seconds / DT)):
        states.append(step(states[-1], setpoint, LIMITS, DT))
    return states


def test_position_setpoint_is_reached_and_held() -> None:
    end = fly(Setpoint(position=np.array([10.0, -4.0, -5.0])), 20.0)[-1]
    np.testing.assert_allclose(end.position, [10.0, -4.0, -5.0], atol=0.01)
    assert np.linalg.norm(end.velocity) < 0.01


def test_velocity_setpoint_is_followed() -> None:
    end = fly(Setpoint(velocity=np.array([0.0, 1.5, 0.0])), 5.0)[-1]
    np.testing.assert_allclose(end.velocity, [0.0, 1.5, 0.0], atol=1e-3)


vectors = st.lists(st.floats(-50, 50), min_size=3, max_size=3).map(np.array)


@given(vectors, st.one_of(st.none(), vectors))
def test_speed_and_acceleration_stay_within_limits(
    target: np.ndarray, feed: np.ndarray | None
) -> None:
    for s in fly(Setpoint(position=target, velocity=feed), 4.0):
        assert math.hypot(s.velocity[0], s.velocity[1]) <= LIMITS.max_speed_mps + 1e-6
        assert -LIMITS.max_climb_mps - 1e-6 <= s.velocity[2] <= LIMITS.max_descent_mps + 1e-6
        assert np.linalg.norm(s.acceleration) <= LIMITS.max_accel_mps2 + 1e-9


def test_yaw_turns_no_faster_than_its_limit() -> None:
    states = fly(Setpoint(position=np.array([0.0, 0.0, -5.0]), yaw=math.pi / 2), 0.5)
    turned = [abs(b.yaw - a.yaw) for a, b in itertools.pairwise(states)]
    assert max(turned) <= LIMITS.max_yaw_rate_rps * DT + 1e-12
    assert fly(Setpoint(position=np.zeros(3), yaw=math.pi / 2), 3.0)[-1].yaw == math.pi / 2


def test_the_ground_stops_a_descent() -> None:
    end = fly(Setpoint(velocity=np.array([0.0, 0.0, 1.0])), 10.0)[-1]
    assert end.position[2] == 0.0
    assert end.velocity[2] <= 0.0


def test_the_same_inputs_give_the_same_flight() -> None:
    setpoint = Setpoint(position=np.array([3.0, 4.0, -2.0]), yaw=1.0)
    a, b = fly(setpoint, 3.0), fly(setpoint, 3.0)
    assert all(np.array_equal(x.position, y.position) for x, y in zip(a, b, strict=True))
