"""The simulator as a process: autopilot stub on UDP and obstacle sensor on Zenoh, real time."""

from __future__ import annotations

import asyncio
import contextlib
import math
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from companion.core.record import TruthRecord
from companion.core.wire import DEFAULT_PREFIX, obstacle_key
from companion.shell.zenoh_session import ZenohConfig, open_session
from sim.autopilot import AutopilotConfig, Failure
from sim.recording import truth_record
from sim.scenario import Scenario, load
from sim.sensor import SOURCE, Emission, emitter, publish
from sim.serial_link import SERIAL_BAUD
from sim.udp_links import GCS_PORT, AutopilotServer, gcs_ports, ports
from sim.world import World


@dataclass(frozen=True)
class SimOptions:
    instance: int = 0
    zenoh: ZenohConfig = field(default_factory=ZenohConfig)
    prefix: str = DEFAULT_PREFIX
    gcs_port: int = GCS_PORT
    """Where the autopilot's ground-station link sends (QGroundControl's 14550)."""
    serial: Path | None = None
    """The API link on a pseudo-terminal linked at this path (a UART), not on UDP."""
    vehicle_id: str | None = None
    """The vehicle's id in the keys (default ``drone<instance>``; a fleet's member's id)."""

    @property
    def vehicle(self) -> str:
        return self.vehicle_id or f"drone{self.instance}"


def autopilot_config(scenario: Scenario, instance: int) -> AutopilotConfig:
    """The stub for ``scenario``: boots at its start, takes off to its altitude, with the
    scenario's parameters, radio and failures."""
    spec = scenario.autopilot
    return AutopilotConfig(
        instance=instance,
        start=scenario.vehicle.start,
        takeoff_alt_m=scenario.vehicle.altitude_m,
        params=dict(spec.params),
        rc=spec.rc,
        failures=tuple(
            Failure(f.kind, f.at_s, f.at_s + (f.duration_s or math.inf), f.level, f.mode)
            for f in spec.failures
        ),
        limits=scenario.vehicle.limits(),
    )


class Simulation:
    """Autopilot and sensor for one scenario: ``async with Simulation(...) as sim:``."""

    def __init__(
        self,
        options: SimOptions,
        scenario: Scenario,
        world: World,
        on_truth: Callable[[TruthRecord], None] | None = None,
    ) -> None:
        """``on_truth`` gets where the vehicle really is at every physics step while armed."""
        self.options = options
        self.on_truth = on_truth
        self.scenario = scenario
        self.world = world
        self.server = AutopilotServer(
            autopilot_config(scenario, options.instance), options.gcs_port, options.serial
        )
        self.key = obstacle_key(options.prefix, options.vehicle, SOURCE)
        self.emit = emitter(world, scenario.sensor, options.vehicle, self.key)
        self.started_at = 0.0
        """The loop time the world's clock started (moving obstacles move from here)."""
        self.started_wall = 0.0
        """The same moment on the wall clock, the clock the sensor stamps with."""
        self._stack = contextlib.AsyncExitStack()

    async def __aenter__(self) -> Simulation:
        loop = asyncio.get_running_loop()
        await self._stack.enter_async_context(self.server)
        self.session = await loop.run_in_executor(None, open_session, self.options.zenoh)
        self._stack.callback(self.session.close)
        publisher = self.session.declare_publisher(self.key)
        self._stack.callback(publisher.undeclare)
        token = self.session.liveliness().declare_token(self.key)  # the source is alive
        self._stack.callback(token.undeclare)
        session = self.session

        autopilot = self.server.autopilot

        def put(scan: Emission) -> None:
            if scan.message is not None:  # on the flight controller: over MAVLink
                autopilot.send_sensor(scan.message)
            elif scan.ros:  # where a ROS 2 node's publisher puts it
                session.put(scan.key, scan.payload, attachment=scan.attachment)
            else:
                publisher.put(scan.payload)

        started = self.started_at = loop.time()
        self.started_wall = time.time()

        def pose() -> tuple[tuple[float, float], float]:
            n, e, _ = autopilot.state.position
            return (float(n), float(e)), autopilot.state.yaw

        self.sensor_task = asyncio.create_task(
            publish(
                self.emit,
                self.scenario.sensor,
                put,
                pose,
                lambda: loop.time() - started,
                time.time,
            ),
            name="sensor",
        )
        self._stack.push_async_callback(_cancel, self.sensor_task)
        if self.on_truth is not None:
            truth = asyncio.create_task(self._record_truth(self.on_truth), name="truth")
            self._stack.push_async_callback(_cancel, truth)
        return self

    async def _record_truth(self, on_truth: Callable[[TruthRecord], None]) -> None:
        loop = asyncio.get_running_loop()
        autopilot = self.server.autopilot
        while True:
            if autopilot.armed:
                on_truth(truth_record(loop.time() - self.started_at, autopilot.state, self.world))
            await asyncio.sleep(autopilot.config.physics_dt_s)

    def stop_sensor(self) -> None:
        """Fault injection: the sensor falls silent (its liveliness token stays)."""
        self.sensor_task.cancel()

    async def __aexit__(self, *exc: object) -> None:
        await self._stack.aclose()


async def _cancel(task: asyncio.Task[None]) -> None:
    task.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await task


async def run(path: Path, options: SimOptions) -> None:
    """Run scenario file ``path`` until SIGINT or SIGTERM, printing where everything listens."""
    scenario, world = load(path)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    async with Simulation(options, scenario, world) as sim:
        bind, peer = ports(options.instance)
        gcs_bind, gcs_peer = gcs_ports(options.instance, options.gcs_port)
        listen = sim.options.zenoh.listen if sim.options.zenoh.mode != "client" else []
        print(f"scenario {scenario.name}: {path}", flush=True)
        if options.serial is None:
            api = f"udp 127.0.0.1:{bind}, sending to 127.0.0.1:{peer}"
            url = f"udpin://127.0.0.1:{peer}"
        else:
            api = f"serial {options.serial} -> {sim.server.autopilot_device}"
            url = f"serial://{options.serial}:{SERIAL_BAUD}"
        print(
            f"autopilot: MAVLink on {api}, sysid {1 + options.instance} (MAVSDK: {url})",
            flush=True,
        )
        print(
            f"ground station: MAVLink on udp 127.0.0.1:{gcs_bind}, sending to "
            f"127.0.0.1:{gcs_peer} (QGroundControl, mavproxy.py --master=udpin:127.0.0.1:"
            f"{gcs_peer})",
            flush=True,
        )
        print(
            f"sensor: zenoh key {sim.key} at {scenario.sensor.rate_hz:g} Hz; zenoh "
            f"{sim.options.zenoh.mode}, listen {listen or '-'}, connect "
            f"{sim.options.zenoh.connect or '-'}",
            flush=True,
        )
        await stop.wait()
    print("stopped", flush=True)
