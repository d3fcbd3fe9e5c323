"""The daemon in the loop: real MAVSDK 4 over UDP loopback, real Zenoh on 127.0.0.1."""

from __future__ import annotations

import asyncio
import socket
import threading
import time
from collections.abc import Awaitable, Callable
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from companion.core.mission import Mode
from companion.core.proximity import nearest_m
from companion.shell.zenoh_session import open_session
from sim.autopilot import COMPANION_COMPONENT as COMPANION
from sim.autopilot import HOLD
from sim.realtime import Flying
from sim.udp_links import ports
from sim.vehicle import Limits
from tests.aio import condition, run
from tests.flying import flying, navigating
from tests.ground_station import GroundStation
from tests.zenoh_helpers import client_config

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


def zero_velocity_since(truth: object, t0: float) -> float | None:
    """When the stub first received a setpoint with no velocity after ``t0`` (its loop time)."""
    log = list(truth.setpoint_log)  # type: ignore[attr-defined]  # one atomic copy: another thread appends
    for t, sp in log:
        if t >= t0 and sp.velocity is not None and np.linalg.norm(sp.velocity) < 1e-6:
            return float(t)
    return None


def test_sensor_silence_brakes_and_holds_within_the_configured_age() -> None:
    async def silence() -> None:
        async with flying("u-trap", 13) as f:
            await navigating(f, speed=1.0)
            stopped = time.monotonic()  # the simulator's loop clock is the monotonic clock
            f.in_sim(f.sim.stop_sensor)
            hold_after = f.daemon.config.staleness.hold_after_s
            tick = 1.0 / f.daemon.config.control.rate_hz
            await condition(
                lambda: zero_velocity_since(f.truth, stopped) is not None, hold_after + 2.0
            )
            braked = zero_velocity_since(f.truth, stopped)
            assert braked is not None
            assert braked - stopped <= hold_after + tick + 0.05
            assert "obstacles_lost" in f.daemon.core.reasons
            await condition(lambda: f.daemon.core.mission.mode == Mode.FAILSAFE_HOLD, 1.0)

    run(silence(), timeout=120)


def test_a_stalled_tick_sends_a_brake_not_the_stale_setpoint() -> None:
    async def stall() -> None:
        async with flying("u-trap", 14) as f:
            await navigating(f, speed=1.0)
            d = f.daemon
            original = d.core.pipeline.tick
            stalled: dict[str, float] = {}

            def hung(*args: object, **kwargs: object):  # type: ignore[no-untyped-def]
                d.core.pipeline.tick = original
                stalled["from"] = time.monotonic()
                time.sleep(1.0)  # the fault: a tick that hangs for a second, blocking the loop
                return original(*args, **kwargs)

            d.core.pipeline.tick = hung
            await condition(lambda: "from" in stalled and d.stats.stalls >= 1, 5.0)
            await condition(lambda: zero_velocity_since(f.truth, stalled["from"]) is not None, 1.0)
            braked = zero_velocity_since(f.truth, stalled["from"])
            assert braked is not None
            assert braked - stalled["from"] <= d.config.control.stall_s + 0.15
            assert d.counters["stall_brakes"] >= 1

    run(stall(), timeout=120)


def test_a_lost_autopilot_link_is_waited_for_and_regained() -> None:
    async def cut() -> None:
        async with flying("u-trap", 15) as f:
            await navigating(f, speed=1.0)
            f.in_sim(f.sim.server.cut_link, True)
            await condition(lambda: f.daemon.core.mission.mode == Mode.WAITING_FOR_LINK, 6.0)
            f.in_sim(f.sim.server.cut_link, False)
            await condition(lambda: f.daemon.core.mission.mode == Mode.HOLDING, 6.0)
            assert f.daemon.core.mission.reason == "link regained in flight"

    run(cut(), timeout=120)


def test_the_pilots_hold_is_respected_until_a_resume_command() -> None:
    async def pilot() -> None:
        async with flying("u-trap", 16) as f:
            await navigating(f, speed=1.0)
            d, ap = f.daemon, f.truth
            f.in_sim(ap._set_mode, HOLD, ap.time, "pilot switch")  # the RC switch, on the autopilot
            await condition(lambda: d.core.mission.mode == Mode.HOLDING, 3.0)
            assert d.core.mission.reason == "pilot_override"
            requests = d.core.counters["action_start_offboard"]
            loop = asyncio.get_running_loop()
            until = loop.time() + 2.0
            await condition(lambda: loop.time() >= until or ap.mode != HOLD, 3.0)
            assert ap.mode == HOLD  # the daemon did not fight it
            assert d.core.counters["action_start_offboard"] == requests
            await resume(f)

    run(pilot(), timeout=120)


async def resume(f: Flying) -> None:
    """The operator's ``resume`` over Zenoh, until the daemon navigates and the autopilot is in
    OFFBOARD again."""
    d, loop = f.daemon, asyncio.get_running_loop()
    port = int(f.endpoint.rsplit(":", 1)[1])
    session = await loop.run_in_executor(None, open_session, client_config(port))
    key = f"{d.keys.prefix}/{d.keys.vehicle}/cmd/gcs/resume"
    try:
        await condition(
            lambda: session.put(key, b"{}") or d.core.mission.mode == Mode.NAVIGATING,
            10.0,
            every=0.2,
        )
    finally:
        session.close()
    await condition(lambda: f.truth.mode_name == "OFFBOARD", 5.0)


class RogueAutopilot:
    """Heartbeats from another system id, as a PX4, sent to the daemon's MAVLink port."""

    def __init__(self, port: int, sysid: int = 42) -> None:
        from pymavlink.dialects.v20 import common as mavlink

        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.port = port
        self.mav = mavlink.MAVLink(self, srcSystem=sysid, srcComponent=1)
        self.mavlink = mavlink
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._beat, daemon=True)

    def write(self, data: bytes) -> None:
        self.socket.sendto(data, ("127.0.0.1", self.port))

    def _beat(self) -> None:
        m = self.mavlink
        while not self.stop.wait(0.05):
            self.mav.heartbeat_send(m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_PX4, 157, 0, 4)

    def __enter__(self) -> RogueAutopilot:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(timeout=1.0)
        self.socket.close()


def test_a_heartbeat_from_another_system_first_never_takes_the_link() -> None:
    """The daemon used to bind to whichever autopilot's heartbeat came first, and never fly."""

    async def rogue_first() -> None:
        instance = 17
        with RogueAutopilot(ports(instance)[1]):
            async with flying("u-trap", instance) as f:
                await navigating(f, speed=1.0)
                assert f.truth.mode_name == "OFFBOARD"  # the real autopilot is flown
                await condition(lambda: f.daemon.status()["shell"]["ignored_systems"] == [42], 3)

    run(rogue_first(), timeout=120)


def test_a_pilot_taking_over_in_posctl_stops_the_stream_until_resume() -> None:
    """A ground station on the GCS link: sticks, POSCTL mid-flight, flies it away, resume."""

    async def takeover() -> None:
        with GroundStation() as gs:
            instance = 26
            async with flying("u-trap", instance, gcs_port=gs.port) as f:
                gs.connect(instance)
                await navigating(f, speed=1.0)
                d, ap, loop = f.daemon, f.truth, asyncio.get_running_loop()
                gs.sticks = (0, 0, 500, 0)
                await condition(lambda: ap.rc_present, 3.0)
                set_mode = mavlink.MAV_CMD_DO_SET_MODE
                assert await loop.run_in_executor(None, gs.command, set_mode, 217, 3, 0) == 0
                await condition(lambda: d.core.mission.mode == Mode.HOLDING, 3.0)
                assert d.core.mission.reason == "pilot_override"
                took_over, held = ap.time, d.core.last_step
                # that tick's brake goes out after its step: count from the next tick on
                await condition(lambda: d.core.last_step > held, 1.0)
                sent = d.counters["setpoints"]
                gs.sticks = (0, 1000, 500, 0)  # full right: the pilot flies it east
                start = ap.state.position.copy()
                until = loop.time() + 2.0
                await condition(lambda: loop.time() >= until, 3.0)
                assert ap.state.position[1] - start[1] > 2.0
                gs.sticks = (0, 0, 500, 0)
                late = [sp for t, sp in list(ap.setpoint_log) if t > took_over + 0.5]
                assert all(np.allclose(sp.velocity, 0.0) for sp in late)  # MAVSDK re-sends a brake
                assert d.counters["setpoints"] == sent  # the companion itself sent nothing more
                assert ap.mode_name == "POSCTL"
                await resume(f)

    run(takeover(), timeout=120)


def test_a_low_battery_return_is_noticed_and_named() -> None:
    """SITL's battery drains to critical mid-flight; COM_LOW_BAT_ACT 3 returns the vehicle."""
    autopilot = {"params": {"COM_LOW_BAT_ACT": 3, "SIM_BAT_DRAIN": 14.0, "SIM_BAT_MIN_PCT": 0}}

    async def battery() -> None:
        async with flying("u-trap", 27, autopilot=autopilot) as f:
            d, ap = f.daemon, f.truth
            await navigating(f, speed=0.5)
            await condition(lambda: d.core.mission.mode == Mode.HOLDING, 20.0)
            assert d.core.mission.reason == "autopilot_failsafe"
            status = d.core.status(d.clock())
            assert "battery" in status["autopilot_says"]
            assert status["battery"] < 0.2  # BATTERY_STATUS comes at 0.5 Hz: a little behind
            await condition(lambda: ap.mode_name in ("RTL", "LAND"), 8.0)
            starts = d.core.counters["action_start_offboard"]
            until = ap.time + 2.0
            await condition(lambda: ap.time >= until, 3.0)
            assert d.core.counters["action_start_offboard"] == starts  # it did not fight it

    run(battery(), timeout=120)


def test_a_lost_position_brakes_and_holds() -> None:
    """GPS off through MAV_CMD_INJECT_FAILURE from the ground station, as on a PX4 SITL."""

    async def gps() -> None:
        with GroundStation() as gs:
            autopilot = {"params": {"SYS_FAILURE_EN": 1}}
            instance = 28
            async with flying("u-trap", instance, autopilot=autopilot, gcs_port=gs.port) as f:
                gs.connect(instance)
                d, ap, loop = f.daemon, f.truth, asyncio.get_running_loop()
                await navigating(f, speed=1.0)
                inject = mavlink.MAV_CMD_INJECT_FAILURE
                gps_unit, off = mavlink.FAILURE_UNIT_SENSOR_GPS, mavlink.FAILURE_TYPE_OFF
                assert await loop.run_in_executor(None, gs.command, inject, gps_unit, off) == 0
                lost = ap.time
                await condition(lambda: d.core.mission.mode == Mode.HOLDING, 2.0)
                assert d.core.mission.reason == "position_lost"
                assert ap.time - lost < 1.0
                await condition(lambda: ap.mode_name == "LAND", 3.0)  # PX4's own failsafe
                after = [sp for t, sp in list(ap.setpoint_log) if t > lost + 0.7]
                assert after  # it braked while the autopilot was still in OFFBOARD
                assert all(np.allclose(sp.velocity, 0.0) for sp in after)
                ok = mavlink.FAILURE_TYPE_OK
                assert await loop.run_in_executor(None, gs.command, inject, gps_unit, ok) == 0
                until = ap.time + 2.0
                await condition(lambda: ap.time >= until, 3.0)
                assert d.core.mission.mode in (Mode.HOLDING, Mode.LANDED)  # never resumed alone

    run(gps(), timeout=120)


TELEMETRY_AGE_S = 0.1
"""How old the position a scene was planned from may be when the scene is made (telemetry's
period and its way through MAVSDK, with room for a loaded machine)."""


async def true_clearances(f: Flying, samples: list[tuple[float, float]]) -> None:
    """Append the vehicle's true clearance with its time (the simulator's loop clock), 50 times a
    second: an OBSTACLE_DISTANCE is judged against the truth when it was made, not when heard."""
    while True:
        n, e, _ = f.truth.state.position
        samples.append((f.truth.time, f.world.clearance((float(n), float(e)), 0.0)))
        await asyncio.sleep(0.02)  # nothing moves in the forest: the vehicle's own motion only


def test_the_ground_station_sees_the_companion_and_tunes_it_in_flight() -> None:
    """The companion's heartbeat (component 196), OBSTACLE_DISTANCE (72 sectors from the planning
    window) and STATUSTEXT reach the ground station through the autopilot, as PX4 forwards them;
    the ground station reads and sets the companion's parameters in flight."""

    async def watch() -> None:
        with GroundStation() as gs:
            instance = 29
            async with flying("forest", instance, gcs_port=gs.port) as f:
                gs.connect(instance)
                await navigating(f, speed=1.0)
                loop = asyncio.get_running_loop()

                def heard(match: Callable[[Any], bool], since: int | None = None) -> Awaitable[Any]:
                    return loop.run_in_executor(None, gs.wait, match, 5.0, since)

                samples: list[tuple[float, float]] = []
                sampling = asyncio.create_task(true_clearances(f, samples))
                beyond, errors = [], []
                for _ in range(10):
                    message = await heard(lambda m: m.get_type() == "OBSTACLE_DISTANCE")
                    made = message.time_usec / 1e6 + time.monotonic() - time.time()  # loop clock
                    then = [c for t, c in samples if made - TELEMETRY_AGE_S <= t <= made]
                    seen = nearest_m(list(message.distances), message.max_distance)
                    if then and max(then) < message.max_distance / 100 - 1.0:
                        beyond.append(seen - max(then))  # past the farthest the truth was
                        errors.append(seen - then[-1])
                sampling.cancel()
                beat = await heard(lambda m: m.get_type() == "HEARTBEAT" and from_companion(m))

                def value(name: bytes) -> Callable[[Any], bool]:
                    return lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name.decode()

                mark = gs.mark()
                gs.mav.param_request_read_send(1, COMPANION, b"CA_CRUISE_SPD", -1)
                cruise = (await heard(value(b"CA_CRUISE_SPD"), mark)).param_value
                mark = gs.mark()
                gs.mav.param_set_send(1, COMPANION, b"CA_CRUISE_SPD", 1.0, REAL32)
                await heard(lambda m: value(b"CA_CRUISE_SPD")(m) and m.param_value == 1.0, mark)
                set_at = f.truth.time
                # the governor slows from the old cruise at its acceleration limit, then the
                # autopilot's velocity loop (a first-order lag, 1 / K_v) closes its lag of up
                # to a * 1 / K_v: four time constants leave under 2 % of it (at one second, CI
                # saw 1.099 still closing)
                limits = Limits()
                settled = set_at + (
                    (cruise - 1.0) / f.daemon.config.governor.max_accel_mps2
                    + 4.0 / limits.velocity_gain
                )
                await condition(lambda: f.truth.time >= settled, 8.0)
                speeds = []
                while f.truth.time < settled + 1.5:
                    speeds.append(float(np.hypot(*f.truth.state.velocity[:2])))
                    await asyncio.sleep(0.05)
                mark = gs.mark()
                gs.mav.param_set_send(1, COMPANION, b"CA_CRUISE_SPD", -3.0, REAL32)
                refused = await heard(
                    lambda m: m.get_type() == "STATUSTEXT" and "refused set CA_CRUISE" in m.text,
                    mark,
                )
                mark = gs.mark()
                gs.mav.param_request_read_send(1, COMPANION, b"CA_CRUISE_SPD", -1)
                after = (await heard(value(b"CA_CRUISE_SPD"), mark)).param_value
                texts = [m.text for m in list(gs.heard) if m.get_type() == "STATUSTEXT"]
        config = f.daemon.config
        cell = config.grid.resolution_m
        assert len(errors) >= 5
        assert max(beyond) <= cell, beyond  # never farther than a cell beyond the truth then
        # nearer than the truth, conservative, by at most the painting's two roundings to cells
        # (the evidence's, the inflation disc's) and the tracks' k-sigma growth (a confirmed
        # track's sigma is below the measurement's)
        growth = config.grid.uncertainty_sigmas * config.tracker.measurement_sigma_m
        assert min(errors) >= -(2 * cell + growth), errors
        assert "companion: state takeoff -> navigating: takeoff al" in texts  # 50 chars
        assert beat.get_srcSystem() == 1
        assert cruise == 2.0  # the scenario's cruise speed
        # flown at the new cruise speed once settled: the setpoint's position leads the
        # vehicle by one tick's travel, which the autopilot's position gain turns into up to
        # K_p * 1.0 m/s * 50 ms more (5 %) on fresh telemetry, and steering round the trees
        lead = limits.position_gain * 1.0 / config.control.rate_hz
        assert max(speeds) <= 1.0 + lead + 0.03, speeds
        assert refused.severity == mavlink.MAV_SEVERITY_WARNING
        assert after == 1.0  # the refused value never took

    run(watch(), timeout=90)


def from_companion(m: Any) -> bool:
    return bool(m.get_srcComponent() == COMPANION)
