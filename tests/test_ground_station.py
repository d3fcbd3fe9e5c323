"""Outside ground stations on the stub's GCS link (real UDP loopback), the companion's link beside.

A pymavlink ground station does what an operator does in QGroundControl. Meanwhile MAVSDK on
the API link must keep its telemetry and never see the ground station's replies.
"""

from __future__ import annotations

import asyncio
import math

from pymavlink.dialects.v20 import common as mavlink

from sim import px4_params
from sim.autopilot import AutopilotConfig
from sim.udp_links import AutopilotServer
from tests.aio import condition, drone, first, run
from tests.ground_station import GroundStation

HOME_AMSL = 488.0
INSTANCE = 7


def test_a_ground_station_flies_the_stub_while_the_companions_link_carries_on() -> None:
    async def session() -> None:
        with GroundStation() as gs:
            config = AutopilotConfig(instance=INSTANCE, takeoff_alt_m=2.5)
            async with AutopilotServer(config, gs.port) as server, drone(INSTANCE) as d:
                ap = server.autopilot
                gs.connect(INSTANCE)
                loop = asyncio.get_running_loop()

                def blocking(fn: object, *args: object) -> asyncio.Future[object]:
                    return loop.run_in_executor(None, fn, *args)  # type: ignore[arg-type]

                beat = await blocking(gs.wait, lambda m: m.get_type() == "HEARTBEAT")
                assert (beat.custom_mode, beat.base_mode) == (0x03040000, 1 | 4 | 8 | 16)
                assert beat.autopilot == mavlink.MAV_AUTOPILOT_PX4
                arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
                assert await blocking(gs.command, arm, 1) == 0
                said = [m.text for m in list(gs.heard) if m.get_type() == "STATUSTEXT"]
                assert "Armed by external command" in said  # sent before its ACK
                takeoff = mavlink.MAV_CMD_NAV_TAKEOFF
                altitude = (*[math.nan] * 6, HOME_AMSL + 5.0)
                assert await blocking(gs.command, takeoff, *altitude) == 0
                await condition(lambda: ap.mode_name == "HOLD" and ap.state.position[2] < -4.9, 15)

                since = gs.mark()  # before the request: its reply may come at once
                gs.mav.param_request_read_send(gs.target, 1, b"MIS_TAKEOFF_ALT", -1)
                value = await blocking(gs.wait, lambda m: m.get_type() == "PARAM_VALUE", 5.0, since)
                assert value.param_value == 2.5  # the take-off did not overwrite it

                gs.sticks = (0, 0, 500, 0)  # centred: the pilot's hands on the sticks
                await condition(lambda: ap.rc_present, 2)
                assert await blocking(gs.command, mavlink.MAV_CMD_DO_SET_MODE, 217, 3, 0) == 0
                mode = await first(d.telemetry.subscribe_flight_mode(), lambda m: True, 3)
                await condition(lambda: ap.mode_name == "POSCTL", 2)
                assert await blocking(gs.command, mavlink.MAV_CMD_DO_SET_MODE, 157, 4, 3) == 0
                assert ap.mode_name == "HOLD"

                wire = px4_params.to_wire("COM_LOW_BAT_ACT", 3)
                since = gs.mark()
                gs.mav.param_set_send(
                    gs.target, 1, b"COM_LOW_BAT_ACT", wire, mavlink.MAV_PARAM_TYPE_INT32
                )
                echo = await blocking(
                    gs.wait,
                    lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "COM_LOW_BAT_ACT",
                    5.0,
                    since,
                )
                assert px4_params.from_wire("COM_LOW_BAT_ACT", echo.param_value) == 3

                # The companion's MAVSDK heard it all as telemetry, and none of the replies.
                pv = await first(d.telemetry.subscribe_position_velocity_ned(), lambda p: True, 2)
                assert pv.position.down_m < -4.9
                assert mode.name in ("POSCTL", "HOLD")
                assert (await d.telemetry.flight_mode()).name == "HOLD"
                assert server.gcs_port == gs.port
                assert ap.counters["commands"] >= 4

    run(session(), timeout=90)
