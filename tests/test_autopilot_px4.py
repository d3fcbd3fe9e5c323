"""What the stub does as PX4 does it: links, takeoff, modes, GCS protocols, parameters, failures.

Each test names the PX4 behaviour (``docs/px4-fidelity.md`` says where PX4 specifies it) and
drives the stub with real MAVLink packets on a simulated clock.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim import px4_params
from sim.autopilot import ALTCTL, HOLD, LAND, OFFBOARD, POSCTL, RTL, TAKEOFF, Failure
from tests.stub_harness import GCS_COMPID, GCS_SYSID, POSITION_ONLY, Harness

pytestmark = pytest.mark.own_clock

ACCEPTED = int(mavlink.MAV_RESULT_ACCEPTED)
REJECTED = int(mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
HOME_AMSL = 488.0


def sticks(h: Harness, x: int = 0, y: int = 0, z: int = 500, r: int = 0, link: str = "gcs") -> None:
    h.send(h.client.manual_control_encode(1, x, y, z, r, 0), link)


def fly_sticks(h: Harness, seconds: float, **axes: int) -> None:
    """Hold the sticks for ``seconds``, sending MANUAL_CONTROL at 25 Hz."""
    for _ in range(round(seconds / 0.04)):
        sticks(h, **axes)
        h.run(0.04)


def test_a_reply_goes_to_the_link_it_answers_and_heartbeats_to_every_link() -> None:
    h = Harness()
    h.out.messages()
    h.gcs.messages()
    h.send(
        h.client.command_long_encode(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 242, *[0] * 6), "gcs"
    )
    gcs = [m.get_type() for m in h.gcs.messages()]
    api = [m.get_type() for m in h.out.messages()]
    assert "COMMAND_ACK" in gcs
    assert "HOME_POSITION" in gcs
    assert "COMMAND_ACK" not in api
    assert "HOME_POSITION" not in api
    h.run(1.5)
    assert "HEARTBEAT" in [m.get_type() for m in h.out.messages()]
    assert "HEARTBEAT" in [m.get_type() for m in h.gcs.messages()]


def test_each_link_keeps_its_own_message_intervals() -> None:
    h = Harness()
    h.send(
        h.client.command_long_encode(
            1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 32, -1, *[0] * 5
        ),
        "gcs",
    )
    h.out.messages()
    h.gcs.messages()
    h.run(1.0)
    assert [m.get_type() for m in h.gcs.messages()].count("LOCAL_POSITION_NED") == 0
    assert [m.get_type() for m in h.out.messages()].count("LOCAL_POSITION_NED") == pytest.approx(
        50, abs=1
    )


def test_takeoff_altitude_is_amsl_raised_to_mis_takeoff_alt_and_the_parameter_is_untouched() -> (
    None
):
    h = Harness(takeoff_alt_m=2.5)
    assert h.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    assert h.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, HOME_AMSL + 5.0) == ACCEPTED
    h.run(8.0)
    assert h.ap.mode == HOLD
    assert h.ap.state.position[2] == pytest.approx(-5.0, abs=0.1)
    assert h.ap.params["MIS_TAKEOFF_ALT"] == 2.5


@pytest.mark.parametrize("altitude", [5.0, math.nan])
def test_a_takeoff_below_home_or_nan_goes_to_mis_takeoff_alt(altitude: float) -> None:
    h = Harness(takeoff_alt_m=3.0)
    assert h.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    assert h.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, altitude) == ACCEPTED
    assert h.ap.mode == TAKEOFF
    h.run(8.0)
    assert h.ap.state.position[2] == pytest.approx(-3.0, abs=0.1)
    assert "Using minimum takeoff altitude: 3.00 m" in h.said()
    assert h.ap.params["MIS_TAKEOFF_ALT"] == 3.0


def test_posctl_needs_sticks_then_holds_when_centred_and_flies_where_they_point() -> None:
    h = Harness()
    h.airborne()
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 157, 3, 0) == REJECTED  # no manual control
    sticks(h)
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 157, 3, 0) == ACCEPTED
    start = h.ap.state.position.copy()
    fly_sticks(h, 2.0)
    assert np.linalg.norm(h.ap.state.position - start) < 0.05  # centred: holds
    fly_sticks(h, 3.0, x=1000)  # full forward, heading north
    assert h.ap.state.position[0] - start[0] > 5.0
    assert abs(h.ap.state.velocity[0]) == pytest.approx(3.0, abs=0.2)  # the vehicle's limit
    fly_sticks(h, 3.0)
    stopped = h.ap.state.position.copy()
    fly_sticks(h, 2.0)
    assert np.linalg.norm(h.ap.state.position - stopped) < 0.05
    assert h.ap.base_mode == 1 | 8 | 16 | 64 | 128  # custom, guided, stabilize, manual, armed


def test_base_mode_carries_px4s_flags() -> None:
    h = Harness()
    assert h.ap.base_mode == 1 | 4 | 8 | 16  # HOLD disarmed: custom, auto, guided, stabilize
    h.airborne()
    assert h.ap.base_mode == 157


def test_legacy_set_mode_changes_mode_and_is_acknowledged() -> None:
    h = Harness()
    h.airborne()
    sticks(h)
    h.send(h.client.set_mode_encode(1, 1, ALTCTL), "gcs")
    (ack,) = [m for m in h.gcs.messages() if m.get_type() == "COMMAND_ACK"]
    assert (ack.command, ack.result) == (mavlink.MAV_CMD_DO_SET_MODE, ACCEPTED)
    assert h.ap.mode == ALTCTL


def test_timesync_mission_list_and_ftp_are_answered_at_once() -> None:
    h = Harness()
    h.run(1.0)
    h.gcs.messages()
    h.send(h.client.timesync_encode(0, 123456789), "gcs")
    h.send(h.client.mission_request_list_encode(1, 1, mavlink.MAV_MISSION_TYPE_FENCE), "gcs")
    h.send(h.client.file_transfer_protocol_encode(0, 1, 1, [7, 0, 0, 4] + [0] * 247), "gcs")
    by_type = {m.get_type(): m for m in h.gcs.messages()}
    assert by_type["TIMESYNC"].ts1 == 123456789
    assert by_type["TIMESYNC"].tc1 == pytest.approx(1e9, rel=0.01)  # since boot [ns]
    count = by_type["MISSION_COUNT"]
    assert (count.count, count.mission_type) == (0, mavlink.MAV_MISSION_TYPE_FENCE)
    assert (count.target_system, count.target_component) == (GCS_SYSID, GCS_COMPID)
    nak = bytes(by_type["FILE_TRANSFER_PROTOCOL"].payload)
    assert (nak[0], nak[3], nak[5], nak[12]) == (7, 129, 4, 7)  # seq, NAK, OpenFileRO, unknown


@pytest.mark.parametrize("message", ["GPS_RAW_INT", "VFR_HUD", "BATTERY_STATUS", "ODOMETRY"])
def test_the_streams_gcses_ask_for_are_served(message: str) -> None:
    h = Harness()
    message_id = getattr(mavlink, f"MAVLINK_MSG_ID_{message}")
    assert h.command(mavlink.MAV_CMD_REQUEST_MESSAGE, message_id) == ACCEPTED
    assert h.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, 100_000) == ACCEPTED
    h.run(1.0)
    assert [m.get_type() for m in h.out.messages()].count(message) >= 10


def test_parameters_list_as_px4_types_and_integers_set_bytewise() -> None:
    h = Harness()
    h.send(h.client.param_request_list_encode(1, 1), "gcs")
    values = {m.param_id: m for m in h.gcs.messages() if m.get_type() == "PARAM_VALUE"}
    assert set(values) == set(px4_params.PARAMS)
    action = values["COM_LOW_BAT_ACT"]
    assert action.param_type == mavlink.MAV_PARAM_TYPE_INT32
    assert px4_params.from_wire("COM_LOW_BAT_ACT", action.param_value) == 0
    wire = px4_params.to_wire("COM_LOW_BAT_ACT", 3)
    h.send(h.client.param_set_encode(1, 1, b"COM_LOW_BAT_ACT", wire, mavlink.MAV_PARAM_TYPE_INT32))
    assert h.ap.params["COM_LOW_BAT_ACT"] == 3
    h.send(h.client.param_set_encode(1, 1, b"BAT_CRIT_THR", 7.0, mavlink.MAV_PARAM_TYPE_REAL32))
    assert h.ap.params["BAT_CRIT_THR"] == 0.07  # out of range: refused, said, value kept
    assert h.ap.counters["bad_param"] == 1


def test_critical_battery_holds_then_returns_as_com_low_bat_act_3_says() -> None:
    h = Harness(params={"COM_LOW_BAT_ACT": 3}, failures=(Failure("battery", 20.0, level=0.06),))
    h.airborne()
    h.offboard(5.0, 0.0)
    h.run(20.0 - h.now + 0.1, stream=(POSITION_ONLY, 5.0, 0.0, -2.5))
    assert h.ap.mode == HOLD
    assert "Failsafe: battery critical, RTL" in h.said()
    h.run(5.0, stream=(POSITION_ONLY, 5.0, 0.0, -2.5))
    assert h.ap.mode in (RTL, LAND)
    h.run(20.0)
    assert h.ap.on_ground
    assert np.hypot(*h.ap.state.position[:2]) < 0.3


def test_a_draining_battery_warns_when_low() -> None:
    h = Harness(params={"SIM_BAT_DRAIN": 10.0, "SIM_BAT_MIN_PCT": 10.0})
    h.airborne()
    assert h.ap.battery < 0.3
    h.run(3.0)
    assert h.ap.battery == pytest.approx(0.10)
    assert "Low battery level" in h.said()


def test_gps_loss_stops_the_position_streams_and_descends_after_com_pos_fs_delay() -> None:
    h = Harness(failures=(Failure("gps", 20.0, 28.0),))
    h.airborne()
    h.offboard(3.0, 0.0)
    h.out.messages()
    h.run(20.0 - h.now + 0.5, stream=(POSITION_ONLY, 3.0, 0.0, -2.5))
    assert h.ap.mode == OFFBOARD  # dead-reckoning for COM_POS_FS_DELAY
    h.out.messages()
    h.run(1.0, stream=(POSITION_ONLY, 3.0, 0.0, -2.5))
    messages = h.out.messages()
    kinds = [m.get_type() for m in messages]
    assert "LOCAL_POSITION_NED" not in kinds
    assert "GLOBAL_POSITION_INT" not in kinds
    (raw,) = [m for m in messages if m.get_type() == "GPS_RAW_INT"]
    assert raw.fix_type == mavlink.GPS_FIX_TYPE_NO_FIX
    assert h.ap.mode == LAND
    assert "Failsafe: no position, descending" in h.said()
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 157, 4, 3) == REJECTED  # HOLD needs a position


@pytest.mark.parametrize(("exempt", "expected"), [(0, RTL), (4, OFFBOARD)])
def test_rc_loss_returns_unless_offboard_is_excepted(exempt: int, expected: int) -> None:
    h = Harness(
        rc=True,
        params={"COM_RCL_EXCEPT": exempt, "COM_FAIL_ACT_T": 0.0},
        failures=(Failure("rc", 17.0),),
    )
    h.airborne()
    h.offboard(3.0, 0.0)
    assert h.ap.mode == OFFBOARD
    h.run(17.0 - h.now + 1.0, stream=(POSITION_ONLY, 3.0, 0.0, -2.5))
    assert h.ap.mode == expected


def test_a_geofence_breach_holds_at_gf_max_hor_dist() -> None:
    h = Harness(params={"GF_MAX_HOR_DIST": 4.0})
    h.airborne()
    h.offboard(10.0, 0.0)
    assert h.ap.mode == HOLD
    assert "Geofence exceeded: HOLD" in h.said()
    assert 4.0 < h.ap.state.position[0] < 5.5


def test_a_failed_pre_arm_check_refuses_arming_and_clears_the_armable_bit() -> None:
    h = Harness(failures=(Failure("arm", 0.0, 1.0),))
    assert not h.ap.prearm_ok
    assert h.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == int(mavlink.MAV_RESULT_DENIED)
    assert "Arming denied: pre-arm checks failed" in h.said()
    h.run(1.5)
    assert h.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED


def test_a_refused_mode_change_is_temporarily_rejected() -> None:
    h = Harness(failures=(Failure("mode", 0.0, 20.0, mode="OFFBOARD"),))
    h.airborne()
    h.setpoint(POSITION_ONLY, 0.0, 0.0, -2.5)
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 157, 6, 0) == REJECTED
    h.run(12.0)
    h.setpoint(POSITION_ONLY, 0.0, 0.0, -2.5)
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 157, 6, 0) == ACCEPTED


def test_failure_injection_needs_sys_failure_en() -> None:
    h = Harness()
    gps, off = mavlink.FAILURE_UNIT_SENSOR_GPS, mavlink.FAILURE_TYPE_OFF
    assert h.command(mavlink.MAV_CMD_INJECT_FAILURE, gps, off) == int(mavlink.MAV_RESULT_DENIED)
    h.ap.params["SYS_FAILURE_EN"] = 1
    assert h.command(mavlink.MAV_CMD_INJECT_FAILURE, gps, off) == ACCEPTED
    assert not h.ap.position_valid
    assert h.command(mavlink.MAV_CMD_INJECT_FAILURE, gps, mavlink.FAILURE_TYPE_OK) == ACCEPTED
    assert h.ap.position_valid


def test_posctl_is_what_a_pilot_takes_over_with_and_offboard_comes_back_on_request() -> None:
    h = Harness()
    h.airborne()
    h.offboard(3.0, 0.0)
    sticks(h)
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 217, 3, 0) == ACCEPTED
    assert h.ap.mode == POSCTL
    fly_sticks(h, 2.0, y=1000)  # right: east
    assert h.ap.state.position[1] > 3.0
    h.setpoint(POSITION_ONLY, 3.0, 0.0, -2.5)
    assert h.command(mavlink.MAV_CMD_DO_SET_MODE, 157, 6, 0) == ACCEPTED
