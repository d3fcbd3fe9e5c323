"""Reaction time: an obstacle report put on Zenoh, to the first setpoint that answers it.

The real daemon (`companion run` in its own process, as on a drone; real MAVSDK, real Zenoh on
loopback) cruises across open ground at 2 m/s in real time, flying the simulator in this
process. Again and again a second sensor puts one report: a wall of surface points 2 m ahead
of the vehicle, across its way (points are painted at once; an object would wait for the
tracker's confirmation), at a random phase against the control tick, as a sensor's is (polling
for a steady setpoint would otherwise put it just after a tick). The reaction is the time from
the put to the first setpoint the autopilot stub receives that differs from the steady one
before it: the report's way through Zenoh, ingest, the next control tick, MAVSDK and the UDP
link, all of it. (With the daemon in this process too, as the in-the-loop tests fly it, every
hand-off along that way also waits for this process's GIL: 2-3 ms more at the median.) The
target (issue 19): p99 within one tick (50 ms at 20 Hz) + 3 ms. A report's arrival brings the
next tick forward (``control.early_ticks``), no sooner than half a period after the last: a
wall put in a tick's first half waits for that, one put later is answered at once. The lead
takes the phase out: how long before a setpoint reaches the stub a report must be put to be in
it. ``--no-early-ticks`` ticks on the schedule only, as the daemon did before. ``--lockstep``
flies the same walls on the same core in lockstep, with no network and no other process, and
prints the core's tick times: those of the ticks that first saw a wall, of those inside its
inflation (the vehicle braking into the margin), and of all.
Run: ``python benchmarks/reaction.py [--lockstep] [--no-early-ticks]``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import itertools
import math
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from companion.core.companion import Arrival
from companion.core.record import TickRecord
from companion.core.wire import DEFAULT_PREFIX, ObstacleReport, obstacle_key
from companion.shell.flight_log import FlightLogWriter
from companion.shell.zenoh_session import ZenohConfig, free_local_port, loopback, open_session
from sim import companion_process, lockstep
from sim.app import SimOptions
from sim.companion_config import companion_config
from sim.flight import header_for
from sim.realtime import SimThread
from sim.scenario import GoalSpec, Scenario, load, resolve
from sim.world import World

INSTANCE = 34
AHEAD_M = 2.0
WIDTH_M = 4.0
SETTLE_S = 3.0
"""Between walls: the last one forgotten (the grid's point decay is set below this), the
vehicle back at its cruise."""
TICK_MS = 50.0
CHANGE_MPS = 0.05
METRES_PER_TRIAL = 10.0
"""How far the goal lies for each wall: one is crossed in 3.5 s at 1.7 m/s, its braking included
(at 400 m, whatever the trials, the vehicle arrived after 69)."""


async def until(predicate: Callable[[], bool], timeout_s: float) -> None:
    """Poll ``predicate`` (state in the simulator's thread) every 5 ms until it holds."""
    async with asyncio.timeout(timeout_s):
        while not predicate():
            await asyncio.sleep(0.005)


def since(stub: Any, put: float) -> list[tuple[float, Any]]:
    """The setpoints the stub received since the put, oldest first, and the one before. Only
    those are looked at: this polls in the simulator's process."""
    log = list(stub.setpoint_log)  # a copy: the simulator's thread appends
    newest = list(itertools.takewhile(lambda entry: entry[0] >= put, reversed(log)))
    return log[-len(newest) - 1 :]


def first_tick_s(stub: Any, put: float) -> float:
    """Since the put: how long until the first setpoint of a tick reached the stub. MAVSDK sends
    the last setpoint again between ticks; a tick's moves its position on (the vehicle's plus
    one tick's travel), a repeat does not."""
    received = since(stub, put)
    for (_, old), (t, new) in itertools.pairwise(received):
        if t >= put and not np.array_equal(old.position, new.position):
            return float(t - put)
    return math.nan


def answer_s(stub: Any, put: float, before: np.ndarray) -> float | None:
    """Since the put: how long until the first setpoint whose velocity is not ``before``'s
    (more than ``CHANGE_MPS`` apart; at cruise in the open they are equal to the millimetre)."""
    for t, sp in since(stub, put)[1:]:
        if float(np.linalg.norm(sp.velocity[:2] - before[:2])) > CHANGE_MPS:
            return float(t - put)
    return None


def steady(stub: Any) -> float:
    """The largest change between the setpoints of the last second [m/s]."""
    log = list(stub.setpoint_log)
    now = log[-1][0]
    v = np.array([sp.velocity[:2] for t, sp in log if t > now - 1.0])
    return float(np.abs(np.diff(v, axis=0)).max()) if len(v) > 1 else math.inf


def wall(position: np.ndarray, velocity: np.ndarray, seq: int) -> ObstacleReport:
    """Surface points across the way, ``AHEAD_M`` in front of ``position``."""
    heading = velocity[:2] / np.linalg.norm(velocity[:2])
    across = np.array([-heading[1], heading[0]])
    centre = position[:2] + AHEAD_M * heading
    points = [tuple(centre + s * across) for s in np.linspace(-WIDTH_M / 2, WIDTH_M / 2, 17)]
    return ObstacleReport(
        source="bench", seq=seq, stamp_s=time.time(), points_m=tuple(map(tuple, points))
    )


@contextlib.contextmanager
def flying(scenario: Scenario, world: World, **sections: Any) -> Iterator[tuple[Any, str, str]]:
    """The simulator on a thread here and ``companion run`` flying it from its own process:
    the autopilot stub, the simulator's Zenoh endpoint and the vehicle's id."""
    endpoint = loopback(free_local_port())
    config = companion_config(scenario, INSTANCE, endpoint, **sections)
    options = SimOptions(INSTANCE, ZenohConfig(listen=[endpoint]))
    with (
        tempfile.TemporaryDirectory() as scratch,
        SimThread(options, scenario, world) as sim,
        companion_process.running(config, Path(scratch), "--log-level", "WARNING"),
    ):
        yield sim.server.autopilot, endpoint, config.vehicle.id


def open_ground(trials: int, early: bool) -> tuple[Scenario, World, dict[str, Any]]:
    """Open ground to cruise across for ``trials`` walls, and the config's sections for it
    (``early``: ``control.early_ticks``)."""
    scenario, world = load(resolve("symmetric"))
    far = GoalSpec(position=(50.0 + METRES_PER_TRIAL * trials, 0.0))
    limit = 60.0 + 5.0 * trials
    scenario = scenario.model_copy(update={"obstacles": [], "goal": far, "time_limit_s": limit})
    sections = {
        "grid": {"point_decay_s": SETTLE_S - 0.5},  # each wall gone before the next
        "geofence": {"north_max": far.position[0] + 50.0},  # more trials than its 1 km allows
        "control": {"early_ticks": early},
    }
    return scenario, type(world)(), sections


async def measure(trials: int, early: bool) -> list[tuple[float, float]]:
    """For each wall: the reaction and the time to the first tick's setpoint after the put [ms]."""
    scenario, world, sections = open_ground(trials, early)
    with flying(scenario, world, **sections) as (stub, endpoint, vehicle):
        session = open_session(ZenohConfig(mode="client", connect=[endpoint], listen=[]))
        publisher = session.declare_publisher(obstacle_key(DEFAULT_PREFIX, vehicle, "bench"))

        def cruising() -> bool:
            return bool(np.linalg.norm(stub.state.velocity[:2]) > 1.8)

        await until(cruising, 60.0)
        reactions = []
        rng = np.random.default_rng(0)
        for seq in range(trials):
            await until(cruising, 30.0)
            await until(lambda: steady(stub) < CHANGE_MPS / 5, 30.0)
            before = stub.setpoint_log[-1][1].velocity.copy()
            await asyncio.sleep(float(rng.uniform(0.0, TICK_MS / 1e3)))  # a sensor's phase
            report = wall(stub.state.position, stub.state.velocity, seq)
            put = time.monotonic()  # the stub's clock: its loop's, monotonic
            publisher.put(report.to_json())

            await until(lambda: answer_s(stub, put, before) is not None, 5.0)  # noqa: B023
            reaction = (answer_s(stub, put, before) or math.nan) * 1e3
            reactions.append((reaction, first_tick_s(stub, put) * 1e3))
            print(f"wall {seq + 1}: {reaction:.1f} ms", flush=True)
            await asyncio.sleep(SETTLE_S)  # pacing the trials, not waiting for an event
        publisher.undeclare()
        session.close()
        return reactions


def in_lockstep(trials: int, early: bool) -> dict[str, list[float]]:
    """The same walls in lockstep: the tick times [ms] of the ticks that first saw a wall, of
    those inside the inflation, and of all."""
    scenario, world, sections = open_ground(trials, early)
    config = companion_config(scenario, **sections)
    header = header_for(scenario, Path("."), "lockstep", config.grid.resolution_m, None)
    ticks: list[TickRecord] = []
    flight = lockstep.Flight(scenario, world, FlightLogWriter(header), config, ticks.append)
    walls: list[float] = []

    def put(t: float) -> None:
        """A wall when cruising, ``SETTLE_S`` after the last (the sensor's phase: the physics
        step's against the tick's)."""
        state = flight.stub.state
        cruising = np.linalg.norm(state.velocity[:2]) > 1.8
        if len(walls) < trials and cruising and t - (walls[-1] if walls else 0.0) >= SETTLE_S:
            report = wall(state.position, state.velocity, len(walls))
            payload = report.model_copy(update={"stamp_s": t}).to_json()
            flight.report(Arrival("bench", payload, t))
            walls.append(t)

    lockstep.run([flight], scenario.time_limit_s, on_step=put)
    seen = [next(r.tick_ms for r in ticks if r.t >= t) for t in walls]
    inflated = [r.tick_ms for r in ticks if "inside_inflation" in r.reasons]
    return {
        "first_sees_a_wall": seen,
        "inside_inflation": inflated,
        "all": [r.tick_ms for r in ticks],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--lockstep", action="store_true", help="the core's ticks, offline")
    parser.add_argument(
        "--no-early-ticks", action="store_true", help="ticks on the schedule only (as before)"
    )
    args = parser.parse_args()
    early = not args.no_early_ticks
    if args.lockstep:
        for name, ms in in_lockstep(args.trials, early).items():
            p50, p99 = np.percentile(ms, [50, 99])
            print(f"ticks {name} ({len(ms)}): {name}_p50 {p50:.2f} ms, {name}_p99 {p99:.2f} ms")
        return
    walls = asyncio.run(measure(args.trials, early))
    ms = [reaction for reaction, _ in walls]
    p99 = float(np.percentile(ms, 99))
    print(
        f"reaction over {len(ms)} walls: p50 {statistics.median(ms):.1f} ms, "
        f"p99 {p99:.1f} ms, max {max(ms):.1f} ms (target p99 <= {TICK_MS + 3:g} ms: "
        f"{'met' if p99 <= TICK_MS + 3 else 'missed'}); mean {statistics.fmean(ms):.1f} ms"
    )
    print(lead(walls))


def lead(walls: list[tuple[float, float]]) -> str:
    """How long before a setpoint reaches the stub a report must be put to be in it: the
    tick's phase taken out. A wall answered by the first tick's setpoint after its put was
    early enough; one answered later was not (that tick had read its reports already)."""
    caught = [first for reaction, first in walls if reaction == first]
    missed = [first for reaction, first in walls if reaction > first]
    in_time = f"{min(caught):.1f} ms" if caught else "-"
    too_late = f"{max(missed):.1f} ms" if missed else "-"
    return (
        f"lead: the first tick's setpoint after the put answered {len(caught)} of {len(walls)} "
        f"walls; the shortest lead that was in time {in_time}, the longest too late {too_late} "
        "(the report's way through Zenoh to the daemon, and from the tick's start to the stub)"
    )


if __name__ == "__main__":
    main()
