"""Flights whose only obstacle data is ROS 2: the simulated lidar publishes LaserScan on
rmw_zenoh's keys (CDR, with rmw_zenoh's attachment) or PointCloud2 on the bridge's, and the
companion decodes it. Without accepted data it would hold (``obstacles_lost``), so reaching
the goal proves the messages got in; avoiding contact, that they were placed right.

In real time (real Zenoh on 127.0.0.1, real MAVSDK): the U-trap by LaserScan on rmw_zenoh's keys
with its attachment; the forest both ways and the U-trap by PointCloud2 on the bridge's keys in
lockstep, on the same core (a real-time forest flight costs CI half a minute more).
"""

from __future__ import annotations

import pytest

from sim import flight
from sim.flight import Mode
from sim.scenario import SHIPPED, Scenario, load
from sim.summary import summarize
from tests.flying import assert_flown_well


def as_ros(name: str, kind: str, keys: str) -> Scenario:
    scenario, _ = load(SHIPPED / f"{name}.toml")
    sensor = scenario.sensor.model_copy(update={"ros": kind, "ros_keys": keys})
    return scenario.model_copy(update={"sensor": sensor})


@pytest.mark.parametrize(
    ("name", "kind", "keys", "mode", "instance"),
    [
        ("u-trap", "laser_scan", "rmw_zenoh", "realtime", 10),
        pytest.param("forest", "point_cloud", "bridge", "lockstep", 0, marks=pytest.mark.own_clock),
        pytest.param(
            "forest", "laser_scan", "rmw_zenoh", "lockstep", 0, marks=pytest.mark.own_clock
        ),
        pytest.param("u-trap", "point_cloud", "bridge", "lockstep", 0, marks=pytest.mark.own_clock),
    ],
)
def test_a_flight_on_ros_2_lidar_data_alone_reaches_the_goal_without_contact(
    name: str, kind: str, keys: str, mode: Mode, instance: int
) -> None:
    scenario = as_ros(name, kind, keys)
    flown = summarize(flight.fly(scenario, SHIPPED, mode, None, instance))
    assert_flown_well(flown)
    assert "obstacles_lost" not in flown.failsafes
