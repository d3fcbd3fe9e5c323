"""Shared fixtures: the Moving AI benchmark files the package ships, hypothesis profiles."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from companion.study.movingai import benchmark_folder

REPO = Path(__file__).resolve().parents[1]

# Simulator instances (the PX4 SITL layout: the stub binds UDP 14580+i and MAVSDK 14540+i, the
# ground-station link 18570+i), one per test that flies on the wall clock, so two running at once
# (`make test` runs two at a time) never meet. All below 40: at 40, MAVSDK's 14580 is instance
# 0's stub. 0 `companion sim`'s default (the README's flight); 1-5 test_autopilot_mavsdk; 6
# test_sensor; 7 test_ground_station; 8 test_mavproxy; 9 test_monitoring; 10 and 11 the ROS 2
# and autopilot-sensor flights; 12 and 30 the interrupted `companion sim`; 13-17 and 26-29
# test_daemon_in_the_loop; 18-19 the real-time fleet and its stop (one xdist group: one at a
# time); 20 the link's telemetry; 21-23 test_stops; 24-25 test_sim_realtime; 31 the port in
# use; 32 the link's second wait; 36-37 test_systemd; 39 test_refusals; 33-35 and 38 the
# benchmarks (daemon_cpu, reaction, soak, view, and timing.py by default 38: one beside `make
# test` does not meet it). Lockstep needs none (0).
MOVINGAI = benchmark_folder()

# Derandomized so a CI failure reproduces; no deadline because these machines are noisy.
settings.register_profile(
    "default", derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("default")


@pytest.fixture(scope="session")
def movingai() -> Path:
    """The folder of Moving AI maps and scenarios the package ships."""
    return MOVINGAI


def map_names() -> list[str]:
    """Every ``.map`` in the benchmark folder, for parametrize (its absence fails collection)."""
    names = sorted(p.name for p in MOVINGAI.glob("*.map"))
    if not names:
        raise RuntimeError(f"no Moving AI maps in {MOVINGAI}: the package data is missing")
    return names
