"""In the loop: the real daemon (real MAVSDK, real Zenoh on 127.0.0.1) flying the simulator."""

from __future__ import annotations

import asyncio
import contextlib
import math
import threading
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Any

from companion.daemon import Daemon
from companion.mission import Mode
from companion.settings import CompanionConfig
from companion.zenoh_session import ZenohConfig
from sim.app import SimOptions, Simulation
from sim.scenario import Scenario, load, resolve
from sim.world import World
from tests.aio import condition
from tests.zenoh_helpers import free_port


@dataclass
class Flight:
    daemon: Daemon
    sim: Simulation
    scenario: Scenario
    world: World
    endpoint: str
    sim_thread: SimThread | None
    min_clearance: float = math.inf

    def in_sim(self, fn: Callable[..., Any], *args: Any) -> None:
        """Fault injection on the simulator's own loop."""
        assert self.sim_thread is not None
        self.sim_thread.call(fn, *args)

    @property
    def truth(self) -> Any:
        return self.sim.server.autopilot

    async def navigating(self, speed: float = 0.5, timeout: float = 40.0) -> None:
        """Until the daemon is navigating and the vehicle moves."""
        await condition(
            lambda: (
                self.daemon.mission.mode == Mode.NAVIGATING
                and math.hypot(*self.truth.state.velocity[:2]) > speed
            ),
            timeout,
        )


def config_for(
    scenario: Scenario, instance: int, endpoint: str, **sections: Any
) -> CompanionConfig:
    v = scenario.vehicle
    data: dict[str, Any] = {
        "vehicle": {
            "id": f"drone{instance}",
            "radius_m": v.radius_m,
            "altitude_m": v.altitude_m,
            "auto_arm": True,
        },
        "mavlink": {"url": f"udpin://0.0.0.0:{14540 + instance}"},
        "zenoh": {"connect": [endpoint]},
        "governor": {"max_speed_mps": v.max_speed_mps},
        "navigator": {"cruise_speed_mps": min(2.0, v.max_speed_mps)},
        "mission": {"goal": list(scenario.goal.position)},
    }
    for name, values in sections.items():
        data[name] = data.get(name, {}) | values
    return CompanionConfig.model_validate(data)


class SimThread:
    """The simulator on its own thread and event loop, as an autopilot is its own computer: a
    stalled daemon loop must not stall it."""

    def __init__(self, options: SimOptions, scenario: Scenario, world: World) -> None:
        self.started = threading.Event()
        self._stop: asyncio.Event | None = None
        self.loop: asyncio.AbstractEventLoop | None = None
        self.sim: Simulation | None = None
        self.error: BaseException | None = None

        async def main() -> None:
            self.loop = asyncio.get_running_loop()
            self._stop = asyncio.Event()
            async with Simulation(options, scenario, world) as sim:
                self.sim = sim
                self.started.set()
                await self._stop.wait()

        def target() -> None:
            try:
                asyncio.run(main())
            except BaseException as exc:  # reported to the test, which fails on it
                self.error = exc
                self.started.set()

        self.thread = threading.Thread(target=target, name="simulator", daemon=True)

    def call(self, fn: Callable[..., Any], *args: Any) -> None:
        """Run ``fn(*args)`` on the simulator's loop (fault injection, thread-safely)."""
        assert self.loop is not None
        self.loop.call_soon_threadsafe(fn, *args)

    def __enter__(self) -> Simulation:
        self.thread.start()
        assert self.started.wait(20), "the simulator did not start"
        if self.error is not None:
            raise self.error
        assert self.sim is not None
        return self.sim

    def __exit__(self, *exc: object) -> None:
        if self.loop is not None and self._stop is not None:
            self.loop.call_soon_threadsafe(self._stop.set)
        self.thread.join(10)


@contextlib.asynccontextmanager
async def flying(name: str, instance: int, **sections: Any) -> AsyncIterator[Flight]:
    """The simulator for scenario ``name`` and the daemon flying it, cleaned up afterwards."""
    path = resolve(name)
    scenario, world = load(path)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    options = SimOptions(path, instance, ZenohConfig(listen=[endpoint]))
    thread = SimThread(options, scenario, world)
    with thread as sim:
        daemon = Daemon(config_for(scenario, instance, endpoint, **sections))
        ready = asyncio.Event()
        run = asyncio.create_task(daemon.run(ready), name="daemon")
        flight = Flight(daemon, sim, scenario, world, endpoint, thread)
        watch = asyncio.create_task(_watch(flight), name="clearance")
        try:
            async with asyncio.timeout(20):
                await ready.wait()
            yield flight
            assert not run.done(), "the daemon stopped by itself"
        finally:
            for task in (watch, run):
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task


async def _watch(flight: Flight) -> None:
    """Sample the true clearance while airborne (measurement, at 20 Hz)."""
    started = flight.sim.started_at
    while True:
        ap = flight.truth
        n, e, d = ap.state.position
        if ap.armed and d < -0.5:
            t = time.monotonic() - started
            clearance = flight.world.clearance((float(n), float(e)), t)
            flight.min_clearance = min(flight.min_clearance, clearance)
        await asyncio.sleep(0.05)
