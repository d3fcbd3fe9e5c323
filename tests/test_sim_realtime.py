"""Shipped scenarios through the real-time stack (the daemon, real MAVSDK 4 over UDP loopback,
real Zenoh on 127.0.0.1) agree with lockstep under ``realistic`` timing: the same outcome, no
stall, and a flight time within ``TIME_TOLERANCE`` of lockstep's seeded spread
(``tests/flying.py``).

Two of them here, the paper's example and the moving obstacle (a mover predicted across the
real clock), because CI has 20 minutes for everything: the others fly the same stack for a minute
or more each (movingai-room nearly three), and ``companion suite`` flies them all in real time.
``u-trap``, the default scenario, is flown by the README's command in ``test_sim_command.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.shell.flight_log import read
from sim import flight
from sim.scenario import SHIPPED, load
from sim.summary import summarize
from tests.flying import assert_agrees_with_lockstep, assert_flown_well

REAL_TIME = ["paper-example", "moving-obstacle"]


@pytest.mark.parametrize(("name", "instance"), [(n, 24 + i) for i, n in enumerate(REAL_TIME)])
def test_shipped_scenario_flies_in_real_time_and_agrees_with_lockstep(
    name: str, instance: int, movingai: Path, tmp_path: Path
) -> None:
    path = SHIPPED / f"{name}.toml"
    scenario, _ = load(path)
    log_path = tmp_path / "flight.mcap"
    real = summarize(flight.fly(scenario, path.parent, "realtime", log_path, instance))
    assert_flown_well(real)
    assert_agrees_with_lockstep(real, scenario, path.parent)
    assert real.setpoint_rate_hz > 15.0  # 20 Hz configured; a setpoint stream, not a trickle
    states = [r.state for r in read(log_path).ticks]  # the log on disk is the whole flight
    assert states[0] == "waiting_for_link"
    assert {"arming", "takeoff", "navigating"} <= set(states)
