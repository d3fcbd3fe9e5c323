"""The autopilot stub flown by the real MAVSDK 4 over UDP loopback (nothing stands in for it)."""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
import time

import numpy as np
import pytest
from mavsdk.asyncio.plugins.offboard import OffboardError, PositionNedYaw, VelocityNedYaw

from companion.core.companion import VehicleAction
from companion.core.mission import Action
from companion.core.types import Setpoint
from companion.shell.vehicle_link import VehicleLink
from sim.autopilot import AutopilotConfig
from sim.udp_links import AutopilotServer, ports
from tests.aio import condition, drone, first, run

ALTITUDE = 5.0


def config(instance: int) -> AutopilotConfig:
    return AutopilotConfig(instance=instance, start=(1.0, -2.0), takeoff_alt_m=ALTITUDE)


async def take_off(d: object, server: AutopilotServer) -> None:
    tel, act = d.telemetry, d.action  # type: ignore[attr-defined]
    await first(tel.subscribe_health(), lambda h: h.is_armable and h.is_local_position_ok, 10)
    await act.arm()
    await first(tel.subscribe_armed(), bool, 5)
    await act.takeoff()
    await first(
        tel.subscribe_position_velocity_ned(), lambda pv: pv.position.down_m < -(ALTITUDE - 0.1), 15
    )
    await first(tel.subscribe_flight_mode(), lambda m: m.name == "HOLD", 5)


def test_a_whole_flight_with_telemetry_that_agrees_with_truth() -> None:
    async def flight() -> None:
        async with AutopilotServer(config(1)) as server, drone(1) as d:
            truth = server.autopilot
            tel, off = d.telemetry, d.offboard
            home = await first(tel.subscribe_home(), lambda h: math.isfinite(h.latitude_deg), 10)
            assert abs(home.relative_altitude_m) < 0.5
            await take_off(d, server)
            assert truth.mode_name == (await tel.flight_mode()).name == "HOLD"
            assert truth.state.position[2] < -(ALTITUDE - 0.15)

            # Offboard as the MAVSDK examples start it: one setpoint, then start (PX4's
            # offboardCheck wants a setpoint younger than COM_OF_LOSS_T, nothing more).
            await off.set_position_ned(PositionNedYaw(1.0, -2.0, -ALTITUDE, 0.0))
            await off.start()
            await first(tel.subscribe_flight_mode(), lambda m: m.name == "OFFBOARD", 3)
            assert truth.mode_name == "OFFBOARD"
            await first(tel.subscribe_landed_state(), lambda s: s.name == "IN_AIR", 2)  # 5 Hz

            target = np.array([7.0, 2.0, -ALTITUDE])
            await off.set_position_ned(PositionNedYaw(*target, 90.0))
            pv = await first(
                tel.subscribe_position_velocity_ned(),
                lambda pv: (
                    np.linalg.norm(
                        [
                            pv.position.north_m - 7.0,
                            pv.position.east_m - 2.0,
                            pv.position.down_m + ALTITUDE,
                        ]
                    )
                    < 0.3
                ),
                20,
            )
            seen = np.array([pv.position.north_m, pv.position.east_m, pv.position.down_m])
            assert np.linalg.norm(seen - truth.state.position) < 0.15  # one 50 Hz sample behind

            await off.set_velocity_ned(VelocityNedYaw(0.0, 1.0, 0.0, 90.0))
            pv = await first(
                tel.subscribe_position_velocity_ned(),
                lambda pv: abs(pv.velocity.east_m_s - 1.0) < 0.02,
                10,
            )
            assert abs(pv.velocity.north_m_s) < 0.05
            assert abs(truth.state.velocity[1] - 1.0) < 0.05

            # The stream stops (the plugin goes away): HOLD within COM_OF_LOSS_T + 0.3 s.
            loop = asyncio.get_running_loop()
            stopped = loop.time()
            d.offboard.destroy()
            await first(tel.subscribe_flight_mode(), lambda m: m.name == "HOLD", 1.3)
            assert loop.time() - stopped <= 1.0 + 0.3
            assert truth.mode_changes[-1][2] == "offboard setpoints lost (COM_OF_LOSS_T)"

            health = await tel.health()
            assert health.is_armable
            assert health.is_global_position_ok
            assert await tel.armed() == truth.armed

            await d.action.land()
            await first(tel.subscribe_landed_state(), lambda s: s.name == "ON_GROUND", 15)
            await first(tel.subscribe_armed(), lambda armed: not armed, 5)  # PX4 disarms landed
            assert not truth.armed
            assert truth.state.position[2] == 0.0

    run(flight(), timeout=90)


def test_a_second_wait_for_the_autopilot_keeps_the_first_binding() -> None:
    """Bound once, the link answers at once and keeps its plugins: a second binding would
    subscribe position and attitude twice (and drop the first plugin while samples arrive)."""
    instance = 32

    async def flight() -> None:
        url = f"udpin://127.0.0.1:{ports(instance)[1]}"
        async with (
            AutopilotServer(config(instance)),
            VehicleLink(url, system_id=1 + instance) as link,
        ):
            assert await link.wait_for_autopilot(10.0)
            bound = link.system, link.telemetry_plugin
            assert await link.wait_for_autopilot(0.0)
            assert (link.system, link.telemetry_plugin) == bound

    run(flight(), timeout=30)


def test_the_links_telemetry_agrees_with_truth_and_is_fresh() -> None:
    """VehicleLink takes position and attitude on MAVSDK's own thread: what it holds is the
    truth of one 50 Hz sample ago, stamped as it arrived, and the yaw follows a turn."""
    instance = 20

    async def flight() -> None:
        url = f"udpin://127.0.0.1:{ports(instance)[1]}"
        async with (
            AutopilotServer(config(instance)) as server,
            VehicleLink(url, system_id=1 + instance) as link,
        ):
            truth = server.autopilot
            assert await link.wait_for_autopilot(10.0)
            streaming = asyncio.create_task(link.stream_telemetry())
            await condition(lambda: link.telemetry.healthy, 10.0)
            await link.perform(VehicleAction(Action.ARM))
            await link.perform(VehicleAction(Action.TAKEOFF, altitude_m=ALTITUDE))
            await condition(lambda: link.telemetry.flight_mode == "HOLD" and truth.armed, 20.0)
            turned = Setpoint(truth.state.position.copy(), np.zeros(3), math.pi / 2)
            await link.send(turned)
            await link.perform(VehicleAction(Action.START_OFFBOARD))
            await condition(lambda: abs(truth.state.yaw - math.pi / 2) < 0.01, 10.0)
            await condition(lambda: abs(link.telemetry.yaw - math.pi / 2) < 0.01, 1.0)
            seen = link.telemetry
            assert np.linalg.norm(seen.position - truth.state.position) < 0.15
            assert abs(time.time() - seen.stamp_s) < 0.1
            streaming.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await streaming

    run(flight(), timeout=60)


def test_offboard_is_refused_without_a_setpoint() -> None:
    async def refused() -> None:
        async with AutopilotServer(config(2)) as server, drone(2) as d:
            await take_off(d, server)
            with pytest.raises(OffboardError) as refusal:
                await d.offboard.start()  # MAVSDK's own check: no setpoint was ever set
            assert refusal.value.result.name == "NO_SETPOINT_SET"
            ap = server.autopilot
            rejected = ap.command(176, (157, 6, 0, 0, 0, 0, 0), ap.time)  # DO_SET_MODE OFFBOARD
            assert rejected == 1  # MAV_RESULT_TEMPORARILY_REJECTED: no offboard signal
            assert ap.mode_name == "HOLD"
            assert ap.counters["offboard_refused"] == 1

    run(refused(), timeout=60)


def test_two_vehicles_fly_at_once_on_their_own_ports() -> None:
    async def both() -> None:
        async with (
            AutopilotServer(config(3)) as one,
            AutopilotServer(config(4)) as two,
            drone(3) as d1,
            drone(4) as d2,
        ):
            await asyncio.gather(take_off(d1, one), take_off(d2, two))
            assert one.autopilot.armed
            assert two.autopilot.armed
            assert one.autopilot.config.sysid != two.autopilot.config.sysid
            await d1.action.land()
            await first(d1.telemetry.subscribe_landed_state(), lambda s: s.name == "ON_GROUND", 15)
            assert two.autopilot.mode_name == "HOLD"  # the other one is unaffected
            assert two.autopilot.state.position[2] < -(ALTITUDE - 0.15)

    run(both(), timeout=90)


def test_malformed_mavlink_is_counted_and_the_link_keeps_working() -> None:
    async def hostile() -> None:
        async with AutopilotServer(config(5)) as server, drone(5) as d:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                for junk in (b"", b"\xfd\x09garbage", bytes(range(256)), b"\xfe" * 300):
                    s.sendto(junk, ("127.0.0.1", 14585))
            await condition(lambda: server.autopilot.counters["malformed"] >= 3, 5)
            await take_off(d, server)  # still flies

    run(hostile(), timeout=60)
