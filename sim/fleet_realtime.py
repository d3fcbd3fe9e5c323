"""A fleet in real time: per vehicle its own simulator (autopilot stub and sensor, on its own
thread) and its own ``companion run`` process, all meeting through Zenoh routers (``companion
router`` processes, meshed) on loopback; nothing is shared but the network.

Vehicle ``k`` connects to the routers starting with router ``k mod n`` (a client fails over to
the next when its router goes). The judge is the simulators' truth: every physics step, each
vehicle against every other's latest true position. A router can be killed mid-flight to see
the fleet keep its separation through the others.
"""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from companion.core.record import TruthRecord
from companion.core.wire import DEFAULT_PREFIX
from companion.shell.zenoh_session import ZenohConfig, free_local_port, loopback, open_session
from sim import companion_process
from sim.app import SimOptions
from sim.companion_config import companion_config
from sim.fleet import Separations
from sim.realtime import SimThread
from sim.scenario import STARTUP_S, FleetScenario, Scenario, build_world

REACHED_M = 1.0
"""A vehicle this near its goal and slower than ``REACHED_MPS`` has arrived (the truth's
judgement: the companions' own logs are in their processes)."""
REACHED_MPS = 0.3


@dataclass
class Truth:
    """Every vehicle's latest true position (its start until its simulator speaks), judged as
    lockstep judges a fleet (:class:`sim.fleet.Separations`) each time one of them moves."""

    separations: Separations
    positions: npt.NDArray[np.float64]
    goals: list[tuple[float, float]]
    collisions: int = 0
    arrived: set[int] = field(default_factory=set)
    lock: threading.Lock = field(default_factory=threading.Lock)
    paths: list[list[tuple[float, float, float]]] = field(init=False)
    """Per vehicle, ``(t, north, east)`` at every physics step: the picture's paths."""

    def __post_init__(self) -> None:
        self.paths = [[] for _ in self.goals]

    @classmethod
    def of_fleet(cls, members: list[Scenario], names: list[str]) -> Truth:
        return cls(
            Separations(np.array([m.vehicle.radius_m for m in members]), names),
            np.array([m.vehicle.start for m in members], dtype=np.float64),
            [m.goal.position for m in members],
        )

    def of(self, k: int) -> Callable[[TruthRecord], None]:
        """What vehicle ``k``'s simulator calls with each physics step."""

        def seen(record: TruthRecord) -> None:
            self.seen(k, record)

        return seen

    def seen(self, k: int, record: TruthRecord) -> None:
        """A physics step of vehicle ``k`` (on its simulator's thread)."""
        n, e = record.position[0], record.position[1]
        with self.lock:
            self.positions[k] = (n, e)
            self.paths[k].append((record.t, n, e))
            if record.clearance_m is not None and record.clearance_m < self.separations.radii[k]:
                self.collisions += 1
            if math.dist((n, e), self.goals[k]) < REACHED_M and record.speed_mps < REACHED_MPS:
                self.arrived.add(k)
            self.separations.judge(record.t, self.positions)


@dataclass
class Outcome:
    vehicles: int
    reached: int
    contacts: int
    closest_m: float
    collisions: int
    """Physics steps inside an obstacle, all vehicles."""
    time_s: float
    router_killed_at_s: float | None
    heard: dict[str, tuple[int, int]]
    """Per vehicle, from its companion's status at the end: the fleet messages it took, and
    its neighbours stale now (a vehicle whose router died and did not fail over has some)."""

    @property
    def success(self) -> bool:
        return self.reached == self.vehicles and self.contacts == 0 and self.collisions == 0


@contextlib.contextmanager
def router(port: int, mesh: list[int], log: Path) -> Iterator[subprocess.Popen[str]]:
    """``companion router`` on ``port``, meshed with ``mesh``; yielded once it listens."""
    args = [sys.executable, "-m", "companion", "router", "--listen", loopback(port)]
    for other in mesh:
        args += ["--connect", loopback(other)]
    with (
        log.open("w") as errors,
        subprocess.Popen(args, stdout=subprocess.PIPE, stderr=errors, text=True) as process,
    ):
        try:
            assert process.stdout is not None
            line = process.stdout.readline()  # blocks until its session is open
            if not line.startswith("router listening"):
                raise RuntimeError(f"companion router did not start: {log.read_text()[-500:]}")
            yield process
        finally:
            companion_process.stop(process)


def fly(
    fleet: FleetScenario,
    base: Path,
    first_instance: int = 0,
    routers: int = 2,
    kill_router_after_s: float | None = None,
    on_progress: Callable[[float, int], None] | None = None,
    picture: Path | None = None,
) -> Outcome:
    """Fly ``fleet`` in real time; simulator instances from ``first_instance`` (their MAVLink
    ports), ``routers`` meshed routers; the first router killed ``kill_router_after_s`` after
    the first vehicle left its start (None: never); the flight's PNG to ``picture``."""
    world = build_world(fleet, base)
    members = fleet.members()
    names = [v.id for v in fleet.vehicles]
    truth = Truth.of_fleet(members, names)
    ports = [free_local_port() for _ in range(routers)]
    with tempfile.TemporaryDirectory(prefix="fleet-") as scratch, contextlib.ExitStack() as stack:
        folder = Path(scratch)
        processes = [
            stack.enter_context(router(p, ports[:r], folder / f"router{r}.log"))
            for r, p in enumerate(ports)
        ]
        companions: list[subprocess.Popen[bytes]] = []
        for k, (member, name) in enumerate(zip(members, names, strict=True)):
            instance = first_instance + k
            mine = [loopback(ports[(k + r) % routers]) for r in range(routers)]
            client = {"mode": "client", "connect": mine, "listen": []}
            options = SimOptions(instance, ZenohConfig.model_validate(client), vehicle_id=name)
            stack.enter_context(SimThread(options, member, world, truth.of(k)))
            config = companion_config(
                member, instance, None, vehicle={"id": name}, fleet={"enabled": True}, zenoh=client
            )
            log = stack.enter_context((folder / f"{name}.log").open("w"))
            daemon = companion_process.running(config, folder, stdout=log, stderr=subprocess.STDOUT)
            companions.append(stack.enter_context(daemon))
        began = time.monotonic()
        killed_at: float | None = None
        departed: float | None = None
        starts = [m.vehicle.start for m in members]
        deadline = began + STARTUP_S + fleet.time_limit_s
        last = -math.inf
        while time.monotonic() < deadline and len(truth.arrived) < len(members):
            now = time.monotonic() - began
            if departed is None and any(
                math.dist(truth.positions[k], s) > 2.0 for k, s in enumerate(starts)
            ):
                departed = now
            if (
                kill_router_after_s is not None
                and killed_at is None
                and departed is not None
                and now - departed >= kill_router_after_s
            ):
                processes[0].kill()
                killed_at = now
            for k, p in enumerate(companions):
                if p.poll() is not None:
                    raise RuntimeError(
                        f"companion run for {names[k]} exited ({p.returncode}): "
                        f"{(folder / f'{names[k]}.log').read_text()[-800:]}"
                    )
            if on_progress is not None and now - last >= 5.0:
                last = now
                on_progress(now, len(truth.arrived))
            time.sleep(0.1)  # the judge runs on the simulators' threads; this only watches
        elapsed = time.monotonic() - began
        heard = _heard(loopback(ports[-1]), DEFAULT_PREFIX)
    outcome = Outcome(
        len(members),
        len(truth.arrived),
        len(truth.separations.contacts),
        round(truth.separations.closest_m, 3),
        truth.collisions,
        round(elapsed, 1),
        None if killed_at is None else round(killed_at, 1),
        heard,
    )
    if picture is not None:
        from sim.fleet_plot import draw_fleet  # matplotlib loads only for a picture

        with truth.lock:
            paths = [np.array(p, dtype=np.float64).reshape(-1, 3) for p in truth.paths]
        killed = f", router 0 killed at {killed_at:.0f} s" if killed_at is not None else ""
        title = (
            f"{fleet.name} (real time, {routers} routers{killed}): {outcome.reached}/"
            f"{outcome.vehicles} reached in {outcome.time_s:.0f} s\ncontacts "
            f"{outcome.contacts} (red x), steps inside obstacles {outcome.collisions}; "
            "o start, * goal"
        )
        draw_fleet(fleet, paths, truth.separations, title, base, picture)
    return outcome


def _heard(through: str, prefix: str) -> dict[str, tuple[int, int]]:
    """Every companion's fleet messages taken and stale neighbours, from its status."""
    config = ZenohConfig.model_validate({"mode": "client", "connect": [through], "listen": []})
    out: dict[str, tuple[int, int]] = {}
    with contextlib.closing(open_session(config)) as session:
        for reply in session.get(f"{prefix}/*/status", timeout=5.0):
            if reply.ok is not None:
                status = json.loads(reply.ok.payload.to_bytes())
                fleet = status.get("fleet", {})
                out[status["vehicle"]] = (fleet.get("received", 0), fleet.get("stale", 0))
    return dict(sorted(out.items()))


def describe(o: Outcome) -> str:
    killed = f", router 0 killed at {o.router_killed_at_s:.0f} s" if o.router_killed_at_s else ""
    return (
        f"{o.reached}/{o.vehicles} vehicles reached their goals in {o.time_s:.0f} s (real time, "
        f"a companion run process each{killed}); contacts {o.contacts}, closest pair "
        f"{o.closest_m:+.2f} m beyond the sum of radii, steps inside obstacles {o.collisions}; "
        f"fleet messages taken (stale neighbours at the end): "
        + ", ".join(f"{v} {n} ({stale})" for v, (n, stale) in o.heard.items())
    )
