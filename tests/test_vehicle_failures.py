"""The companion against the failures a real vehicle has, in lockstep with the PX4 stub.

Each failure is switched on in the scenario (``[autopilot]``), as a user would, and the test
asserts what the companion does about it: it never fights the autopilot's failsafe, says why it
stopped, never flies on old information, and finishes the flight when the failure clears.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from companion.core.record import TickRecord
from sim import flight
from sim.scenario import SHIPPED, AutopilotSpec, load

pytestmark = pytest.mark.own_clock

TAKEN_OFF_S = 12.0
"""By then the lockstep flight has armed, taken off and is navigating (about 9 s)."""


def fly(**autopilot: Any) -> list[TickRecord]:
    """The shipped symmetric scenario (30 m past one cylinder) with ``autopilot``'s settings,
    flown in lockstep with realistic timing: its ticks."""
    scenario, _ = load(SHIPPED / "symmetric.toml")
    scenario = scenario.model_copy(update={"autopilot": AutopilotSpec(**autopilot)})
    return flight.fly(scenario, SHIPPED, "lockstep").ticks


def states(records: list[TickRecord]) -> list[tuple[str, str]]:
    """The mission's states in order, each with its reason, without repeats."""
    out: list[tuple[str, str]] = []
    for r in records:
        if not out or out[-1] != (r.state, r.why):
            out.append((r.state, r.why))
    return out


def test_a_critical_battery_returns_the_vehicle_and_the_companion_says_so() -> None:
    records = fly(
        params={"COM_LOW_BAT_ACT": 3},
        failures=[{"kind": "battery", "at_s": TAKEN_OFF_S, "level": 0.06}],
    )
    assert ("holding", "autopilot_failsafe") in states(records)
    assert not records[-1].reached
    assert records[-1].state == "landed"  # returned home and landed; the companion did not fight
    assert np.hypot(*records[-1].position[:2]) < 0.5


def test_rc_loss_in_offboard_is_the_autopilots_failsafe_not_the_pilots() -> None:
    records = fly(rc=True, failures=[{"kind": "rc", "at_s": TAKEN_OFF_S}])
    assert ("holding", "autopilot_failsafe") in states(records)
    assert records[-1].state == "landed"


def test_a_geofence_breach_stops_the_flight_where_the_autopilot_holds() -> None:
    records = fly(params={"GF_MAX_HOR_DIST": 12.0})
    assert ("holding", "autopilot_failsafe") in states(records)
    holding = [r for r in records if r.state == "holding"]
    assert all(np.hypot(*r.position[:2]) < 14.0 for r in holding)
    assert all(r.setpoint is None for r in holding[20:])  # it stopped streaming


def test_a_failed_pre_arm_check_keeps_the_companion_waiting_then_it_flies() -> None:
    records = fly(failures=[{"kind": "arm", "at_s": 0, "duration_s": 8}])
    arming = next(r.t for r in records if r.state == "arming")
    assert arming >= 8.0  # not armable: it waited, and asked nothing of the autopilot
    assert {r.state for r in records if r.t < 8.0} <= {"waiting_for_link", "ready"}
    assert records[-1].reached


def test_a_refused_offboard_switch_is_retried_and_the_flight_completes() -> None:
    records = fly(failures=[{"kind": "mode", "mode": "OFFBOARD", "at_s": 0, "duration_s": 14}])
    assert records[-1].reached
    navigating = [r.t for r in records if r.state == "navigating"]
    assert navigating[0] < 14.0 < records[-1].t  # streamed while refused, flew once accepted


def test_a_lost_position_brakes_and_holds_and_never_resumes_by_itself() -> None:
    records = fly(failures=[{"kind": "gps", "at_s": TAKEN_OFF_S, "duration_s": 3}])
    assert ("holding", "position_lost") in states(records)
    lost = next(i for i, r in enumerate(records) if r.why == "position_lost")
    assert records[lost].t - TAKEN_OFF_S <= 0.6  # the position timeout, 0.5 s, and a tick
    brakes = [r.setpoint for r in records[lost:] if r.setpoint is not None]
    assert brakes
    assert all(np.allclose(s.velocity, 0.0) for s in brakes)
    assert all(np.allclose(s.position, brakes[0].position) for s in brakes)
    assert "navigating" not in [r.state for r in records[lost:]]
    assert not records[-1].reached
