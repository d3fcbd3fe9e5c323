"""The autopilot stub's rules on a simulated clock, fed real MAVLink packets (no sockets)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim.autopilot import (
    LAND,
    OFFBOARD,
    RTL,
)
from tests.stub_harness import POSITION_ONLY, Harness

pytestmark = pytest.mark.own_clock


def test_takeoff_climbs_to_the_takeoff_altitude_then_holds() -> None:
    h = Harness(takeoff_alt_m=4.0)
    h.airborne()
    assert h.ap.state.position[2] == pytest.approx(-4.0, abs=0.1)


def test_offboard_loss_falls_back_to_hold_after_com_of_loss_t() -> None:
    h = Harness(params={"COM_OF_LOSS_T": 0.7})
    h.airborne()
    h.offboard(5.0, 0.0)
    assert h.ap.mode == OFFBOARD
    last = h.ap.setpoint_time
    h.run(2.0)
    when, mode, why = h.ap.mode_changes[-1]
    assert (mode, why) == ("HOLD", "offboard setpoints lost (COM_OF_LOSS_T)")
    assert 0.7 <= when - last <= 0.7 + 0.02  # to the physics step


def test_offboard_needs_a_setpoint_younger_than_com_of_loss_t_and_nothing_more() -> None:
    """offboardCheck.cpp: one recent setpoint is enough (the canonical MAVSDK pattern), armed
    or not; no setpoint, or one older than COM_OF_LOSS_T, is refused with a STATUSTEXT."""
    h = Harness()
    rejected = int(mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
    h.airborne()
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 157, 6, 0) == rejected  # no setpoint yet
    assert "Switching to OFFBOARD is currently not possible" in h.said()
    h.setpoint(POSITION_ONLY, 0.0, 0.0, -2.5)
    h.run(1.2)
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 157, 6, 0) == rejected  # older than 1 s
    h.setpoint(POSITION_ONLY, 0.0, 0.0, -2.5)
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 157, 6, 0) == 0  # one fresh one
    assert h.ap.mode == OFFBOARD


def test_offboard_is_allowed_disarmed_as_px4_allows_it() -> None:
    h = Harness()
    h.setpoint(POSITION_ONLY)
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0) == 0
    assert h.ap.mode == OFFBOARD
    assert not h.ap.armed


def test_rtl_climbs_flies_home_and_lands() -> None:
    h = Harness(start=(2.0, 3.0), takeoff_alt_m=3.0)
    h.airborne()
    h.offboard(12.0, -5.0)
    assert np.hypot(*(h.ap.state.position[:2] - (12.0, -5.0))) < 0.3
    assert h.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == 0
    assert h.ap.mode == RTL
    h.run(25.0)
    assert [m for _, m, _ in h.ap.mode_changes][-3:] == ["RTL", "LAND", "HOLD"]
    assert np.hypot(*(h.ap.state.position[:2] - (2.0, 3.0))) < 0.3
    assert not h.ap.armed  # disarmed after landing, as PX4 does


def test_land_command_lands_where_it_is() -> None:
    h = Harness()
    h.airborne()
    assert h.command(mavlink.MAV_CMD_NAV_LAND) == 0
    assert h.ap.mode == LAND
    h.run(10.0)
    assert h.ap.on_ground
    assert not h.ap.armed


def test_message_intervals_are_honoured() -> None:
    h = Harness()
    h.out.messages()
    assert h.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 100_000) == 0  # LOCAL_POSITION 10 Hz
    assert h.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, -1) == 0  # ATTITUDE off
    h.run(2.0)
    kinds = [m.get_type() for m in h.out.messages()]
    assert kinds.count("LOCAL_POSITION_NED") == pytest.approx(20, abs=1)
    assert kinds.count("ATTITUDE") == 0
    assert kinds.count("GLOBAL_POSITION_INT") == pytest.approx(100, abs=2)  # default 50 Hz
    assert kinds.count("HEARTBEAT") == pytest.approx(2, abs=1)


def test_requested_messages_and_parameters_are_answered() -> None:
    h = Harness(takeoff_alt_m=3.0)
    assert h.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 242) == 0
    assert h.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 148) == 0
    h.send(h.client.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 6.5, mavlink.MAV_PARAM_TYPE_REAL32))
    (value,) = [m for m in h.out.messages() if m.get_type() == "PARAM_VALUE"]
    assert (value.param_id, value.param_value) == ("MIS_TAKEOFF_ALT", 6.5)
    assert h.command(31999) == mavlink.MAV_RESULT_UNSUPPORTED


def test_bad_input_is_counted_never_raised() -> None:
    h = Harness()
    h.send(h.client.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, *[math.nan] * 7))
    h.setpoint(POSITION_ONLY, n=math.inf)
    h.send(
        h.client.set_position_target_local_ned_encode(
            0, 1, 1, mavlink.MAV_FRAME_BODY_NED, POSITION_ONLY, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
        )
    )
    h.send(h.client.command_long_encode(9, 1, mavlink.MAV_CMD_NAV_LAND, 0, *[0.0] * 7))
    h.ap.receive(b"\x00\x01\x02", h.now)
    assert h.ap.counters["malformed"] == 2  # the NaN command and the junk
    assert h.ap.counters["bad_setpoint"] == 1
    assert h.ap.counters["unexpected"] == 1  # a body-frame setpoint
    assert h.ap.counters["not_for_us"] == 1
    assert h.ap.setpoint is None
