"""Issue 17, findings 10-12, on the real thing: ``companion run`` as its own process (real MAVSDK,
real Zenoh on 127.0.0.1) flying the simulator, stopped with SIGTERM or frozen with SIGSTOP."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import re
import signal
import subprocess
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from companion import __version__
from companion.shell.flight_log import read
from companion.shell.zenoh_session import ZenohConfig, free_local_port, loopback, open_session
from sim import companion_process
from sim.app import SimOptions
from sim.companion_config import companion_config
from sim.realtime import SimThread
from sim.scenario import load, resolve
from tests.aio import condition, run


@dataclass
class Service:
    process: subprocess.Popen[str]
    autopilot: Any
    status_key: str
    endpoint: str

    def speed(self) -> float:
        return float(np.hypot(*self.autopilot.state.velocity[:2]))

    def status(self, session: zenoh.Session) -> dict[str, Any] | None:
        """The daemon's status, asked over Zenoh (its queryable); None if nothing answered."""
        for reply in session.get(self.status_key, timeout=2.0):
            return dict(json.loads(reply.ok.payload.to_bytes()))
        return None


@contextlib.contextmanager
def simulator(instance: int, endpoint: str) -> Iterator[Any]:
    scenario, world = load(resolve("forest"))
    options = SimOptions(instance, ZenohConfig(listen=[endpoint]))
    with SimThread(options, scenario, world) as sim:
        yield scenario, sim


def companion_run(tmp_path: Path, instance: int, endpoint: str) -> subprocess.Popen[str]:
    """``companion run`` in its own process, configured for simulator ``instance``, its flight
    logs in ``tmp_path/flights``."""
    scenario, _ = load(resolve("forest"))
    logs = {"enabled": True, "folder": str(tmp_path / "flights")}
    view = {"enabled": True, "port": 0}
    config = companion_config(scenario, instance, endpoint, log=logs, view=view)
    return companion_process.start(config, tmp_path, stderr=subprocess.PIPE, text=True)


@contextlib.asynccontextmanager
async def service(tmp_path: Path, instance: int) -> AsyncIterator[Service]:
    """The simulator here, and the daemon as a separate process, flying."""
    endpoint = loopback(free_local_port())
    with simulator(instance, endpoint) as (_, sim):
        process = companion_run(tmp_path, instance, endpoint)
        s = Service(process, sim.server.autopilot, f"fleet/drone{instance}/status", endpoint)
        try:
            yield s
        finally:
            if process.poll() is None:
                process.kill()
            process.communicate(timeout=10)


async def flying_fast(s: Service) -> None:
    await condition(lambda: s.autopilot.mode_name == "OFFBOARD" and s.speed() > 0.8, 60.0)


def test_sigterm_mid_flight_brakes_and_holds_before_exiting(tmp_path: Path) -> None:
    """It used to exit in 30-60 ms, the vehicle flying its last setpoint for COM_OF_LOSS_T
    (drift 0.8 m at 1 m/s)."""

    async def main() -> None:
        async with service(tmp_path, 21) as s:
            await flying_fast(s)
            stopped_at = s.autopilot.state.position[:2].copy()
            s.process.send_signal(signal.SIGTERM)
            await asyncio.get_running_loop().run_in_executor(None, s.process.wait, 15)
            _, log = s.process.communicate(timeout=5)
            assert s.process.returncode == 0, log[-2000:]
            lines = log.splitlines()
            assert f"companion {__version__} starting: vehicle drone21, config" in lines[0]
            assert any("state takeoff -> navigating: takeoff altitude reached" in x for x in lines)
            assert any(re.search(r"live view: ws://127\.0\.0\.1:\d+ ", x) for x in lines)
            assert "stopping: braked and holding" in log
            assert "stopped in navigating: " in lines[-1]  # with the counters
            assert "setpoints" in lines[-1]
            (flight,) = (tmp_path / "flights").glob("flight-*.mcap")
            logged = read(flight)
            assert logged.header.mode == "service"
            assert any(t.state == "navigating" for t in logged.ticks)
            assert s.autopilot.mode_name == "HOLD"
            await condition(lambda: s.speed() < 0.05, 5.0)
            drift = math.dist(stopped_at, s.autopilot.state.position[:2])
            assert drift < 0.5

    run(main(), timeout=120)


def test_offboard_lost_to_a_frozen_daemon_is_reported_as_its_own_stall(tmp_path: Path) -> None:
    """After a 2 s SIGSTOP the status used to say pilot_override."""

    async def main() -> None:
        async with service(tmp_path, 22) as s:
            await flying_fast(s)
            s.process.send_signal(signal.SIGSTOP)
            await condition(lambda: s.autopilot.mode_name == "HOLD", 5.0)  # COM_OF_LOSS_T
            s.process.send_signal(signal.SIGCONT)
            loop = asyncio.get_running_loop()
            status: dict[str, Any] = {}

            def holding() -> bool:
                status.update(s.status(session) or {})
                return status.get("state") == "holding"

            session = open_session(ZenohConfig(mode="client", connect=[s.endpoint]))
            try:
                async with asyncio.timeout(10):
                    while not await loop.run_in_executor(None, holding):
                        await asyncio.sleep(0.1)
            finally:
                session.close()
            assert status["reason"] == "companion_stall"
            assert status["counters"]["stalls"] >= 1

    run(main(), timeout=120)


def test_a_daemon_started_before_the_simulator_connects_when_it_comes(tmp_path: Path) -> None:
    """A peer started before its endpoint used to stay alone for good, yet arm and take off."""

    async def main() -> None:
        instance = 23
        endpoint = loopback(free_local_port())
        process = companion_run(tmp_path, instance, endpoint)
        try:
            await asyncio.sleep(2.0)  # the fault: the simulator (and its endpoint) start later
            with simulator(instance, endpoint) as (_, sim):
                s = Service(process, sim.server.autopilot, "", endpoint)
                await flying_fast(s)  # it arms only with fresh obstacle data: Zenoh is up
        finally:
            process.kill()
            process.communicate(timeout=10)

    run(main(), timeout=120)
