"""A real-time simulated flight with the real parts: the daemon flies the simulator through the
real MAVSDK 4 over UDP loopback, and the simulated sensor reaches it over real Zenoh.

The simulator (autopilot stub and sensor) runs on its own thread and event loop, as an autopilot
is its own computer: a stalled daemon loop must not stall it. Its Zenoh session listens on a free
loopback port and the daemon's connects to it: an embedded Zenoh network, nothing to install.
Everything is closed on the way out, whatever ends the flight.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import threading
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Any

from companion.core.mission import Mode
from companion.core.record import TickRecord, TruthRecord
from companion.core.scene import Scene
from companion.errors import SimulationError
from companion.shell.daemon import Daemon, serve
from companion.shell.flight_log import FlightLog, FlightLogWriter
from companion.shell.zenoh_session import ZenohConfig, free_local_port, loopback
from sim.app import SimOptions, Simulation
from sim.companion_config import companion_config
from sim.scenario import STARTUP_S, Scenario
from sim.udp_links import GCS_PORT
from sim.world import World


class SimThread:
    """The simulator on its own thread: ``with SimThread(...) as sim:``."""

    def __init__(
        self,
        options: SimOptions,
        scenario: Scenario,
        world: World,
        on_truth: Callable[[TruthRecord], None] | None = None,
    ) -> None:
        self.started = threading.Event()
        self._stop: asyncio.Event | None = None
        self.loop: asyncio.AbstractEventLoop | None = None
        self.sim: Simulation | None = None
        self.error: BaseException | None = None

        async def main() -> None:
            self.loop = asyncio.get_running_loop()
            self._stop = asyncio.Event()
            async with Simulation(options, scenario, world, on_truth) as sim:
                self.sim = sim
                self.started.set()
                await self._stop.wait()

        def target() -> None:
            try:
                asyncio.run(main())
            except BaseException as exc:  # handed to the thread that started it
                self.error = exc
                self.started.set()

        self.instance = options.instance
        self.thread = threading.Thread(target=target, name="simulator", daemon=True)

    def call(self, fn: Callable[..., Any], *args: Any) -> None:
        """Run ``fn(*args)`` on the simulator's loop (fault injection, thread-safely)."""
        assert self.loop is not None
        self.loop.call_soon_threadsafe(fn, *args)

    def __enter__(self) -> Simulation:
        self.thread.start()
        if not self.started.wait(30):
            raise SimulationError("the simulator did not start within 30 s")
        if self.error is not None:
            raise self.error
        assert self.sim is not None
        return self.sim

    def __exit__(self, *exc: object) -> None:
        if self.loop is not None and self._stop is not None:
            self.loop.call_soon_threadsafe(self._stop.set)
        self.thread.join(10)


@dataclass
class Flying:
    """A flight in progress: the daemon, the simulator, and fault injection into it."""

    daemon: Daemon
    sim: Simulation
    thread: SimThread
    scenario: Scenario
    world: World
    endpoint: str

    def in_sim(self, fn: Callable[..., Any], *args: Any) -> None:
        self.thread.call(fn, *args)

    @property
    def truth(self) -> Any:
        """The autopilot stub: the vehicle's true state."""
        return self.sim.server.autopilot


@contextlib.asynccontextmanager
async def flying(
    scenario: Scenario,
    world: World,
    instance: int = 0,
    log: FlightLogWriter | None = None,
    on_tick: Callable[[TickRecord], None] | None = None,
    gcs_port: int = GCS_PORT,
    on_scene: Callable[[Scene], None] | None = None,
    **sections: Any,
) -> AsyncIterator[Flying]:
    """The simulator for ``scenario`` and the daemon flying it, until the block ends.

    ``gcs_port``: where the autopilot's ground-station link sends. ``sections`` override the
    companion's configuration (``navigator={"cruise_speed_mps": 1}``).
    """
    endpoint = loopback(free_local_port())
    options = SimOptions(instance, ZenohConfig(listen=[endpoint]), gcs_port=gcs_port)
    thread = SimThread(options, scenario, world, log.truth if log is not None else None)
    with thread as sim:

        def record(r: TickRecord) -> None:
            if log is not None:
                log.tick(r)
            if on_tick is not None:
                on_tick(r)

        config = companion_config(scenario, instance, endpoint, **sections)
        daemon = Daemon(config, record if log or on_tick else None, epoch=sim.started_wall)
        if log is not None:
            log.epoch_s = sim.started_wall  # ticks and truth count from the simulator's start
            logged = log.scene_sink(0.0)  # scenes carry the daemon's clock: UNIX time
            if logged is not None:
                daemon.show_scenes(logged)
        if on_scene is not None:
            daemon.show_scenes(on_scene)
        ready = asyncio.Event()
        run = asyncio.create_task(serve(daemon, ready), name="daemon")
        try:
            async with asyncio.timeout(30):
                await ready.wait()
            yield Flying(daemon, sim, thread, scenario, world, endpoint)
            if run.done():
                run.result()  # the daemon's own error, if it ended by itself
                raise SimulationError("the daemon stopped by itself")
        finally:
            run.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await run


async def fly(
    scenario: Scenario,
    world: World,
    log: FlightLogWriter,
    instance: int = 0,
    on_tick: Callable[[TickRecord], None] | None = None,
    on_scene: Callable[[Scene], None] | None = None,
) -> FlightLog:
    """Fly ``scenario`` to its goal, or until its time limit after take-off; return the log."""
    finished = asyncio.Event()
    navigating_since = math.inf

    def watch(r: TickRecord) -> None:
        nonlocal navigating_since
        if r.state == Mode.NAVIGATING:
            navigating_since = min(navigating_since, r.t)
        if r.reached or r.t - navigating_since > scenario.time_limit_s:
            finished.set()
        if on_tick is not None:
            on_tick(r)

    async with flying(scenario, world, instance, log, watch, on_scene=on_scene):
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(STARTUP_S + scenario.time_limit_s):
                await finished.wait()
    return log.log
