"""Flights whose only obstacle data is the flight controller's: a proximity sensor on the
autopilot (sim/autopilot_sensor.py) that the stub streams as OBSTACLE_DISTANCE on its API
link, or a rangefinder looking ahead as DISTANCE_SENSOR, which the companion takes through
MAVSDK's ``mavlink_direct``. Nothing comes over Zenoh, so without those messages the companion
would hold (``obstacles_lost``): reaching the goal proves they got in, avoiding contact that
they were placed right. The U-trap in real time (real MAVSDK, real Zenoh on 127.0.0.1); the
rest in lockstep on the same core. One beam does not find the way out of the U-trap: it
wanders for 90 s and, seeing nothing beside or behind it, touches a wall (the companion does
not keep its motion where its sensors look), so the rangefinder flies the forest.
"""

from __future__ import annotations

import pytest

from sim import flight
from sim.flight import Mode
from sim.scenario import SHIPPED, Scenario, load
from sim.summary import summarize
from tests.flying import assert_flown_well


def on_the_autopilot(name: str, kind: str) -> Scenario:
    scenario, _ = load(SHIPPED / f"{name}.toml")
    sensor = scenario.sensor.model_copy(update={"mavlink": kind})
    return scenario.model_copy(update={"sensor": sensor})


@pytest.mark.parametrize(
    ("name", "kind", "mode", "instance"),
    [
        ("u-trap", "obstacle_distance", "realtime", 11),
        pytest.param("forest", "obstacle_distance", "lockstep", 0, marks=pytest.mark.own_clock),
        pytest.param("u-trap", "obstacle_distance", "lockstep", 0, marks=pytest.mark.own_clock),
        pytest.param(
            "forest", "distance_sensor", "lockstep", 0, marks=pytest.mark.own_clock
        ),  # one beam ahead is enough among trees
    ],
)
def test_a_flight_on_the_autopilots_range_sensor_alone_reaches_the_goal_without_contact(
    name: str, kind: str, mode: Mode, instance: int
) -> None:
    flown = summarize(flight.fly(on_the_autopilot(name, kind), SHIPPED, mode, None, instance))
    assert_flown_well(flown)
    assert "obstacles_lost" not in flown.failsafes
