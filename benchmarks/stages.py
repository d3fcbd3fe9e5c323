"""Where a lockstep tick's time goes, stage by stage: the suite's generated flights, each stage
of the core's step (and the simulator's around it) timed where it is called.

Flies ``--seeds`` of the suite's generated scenarios (``sim/generate.py``) in lockstep as the
suite does (``realistic`` timing, the records alone) and prints, for each stage, its calls, its
mean time a call and a tick, and its share of the flights' time. A stage's time includes the
stages inside it (the navigator holds the descent), and the timing wrapper costs about a
microsecond a call, so the small stages read a little high. The simulator's stages (the PX4
stub's physics, the judge's truth, the sensor's scans, the telemetry samples) are timed too.
``--shipped u-trap,forest`` flies shipped scenarios instead. A stage's share of the flights
holds still where the machine's noise moves every figure: the share of a stage a change did not
touch tells how far the rest moved.
``--kernels`` times every compiled kernel too (numba's, the core's and the simulator's, each
call from Python with its dispatch): how much of a tick is machine code already, and the
kernels that take most of it. The libraries' calls a tick makes (jiter's JSON, pydantic's
schema, construction and serialisation, the MCAP writer) are stages of their own: with the
kernels, what a tick compiled as a whole would still spend. The profiles of the fifteenth and
the twenty-first rounds of issue 19 (``docs/speed.md``) came from this. Run:
``python benchmarks/stages.py``.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import pkgutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba

from companion.core import (
    companion,
    descent,
    ingest,
    navigator,
    pipeline,
    record,
    rolling_grid,
    tracker,
    wire,
)
from companion.shell import flight_log
from sim import autopilot, flight, lockstep, sensor, suite

STAGES: tuple[tuple[Any, str, str], ...] = (  # where each is looked up when it is called
    (companion.Companion, "step", "the core's step"),
    (navigator.Navigator, "decide", "navigator"),
    (navigator.Navigator, "_descend", "  descent (field + descent)"),
    (descent, "plan", "    plan"),
    (navigator.Navigator, "_route", "  A* route"),
    (navigator.Navigator, "_target", "  target"),
    (navigator, "visible_carrot", "  carrot"),
    (companion.Companion, "_take_reports", "reports"),
    (ingest.Ingest, "accept", "  ingest"),
    (ingest, "parsed", "    the JSON read (jiter)"),
    (wire.ObstacleReport, "model_validate", "    the schema (pydantic)"),
    (tracker.Tracker, "update", "  tracker"),
    (rolling_grid.RollingGrid, "occupancy", "occupancy"),
    (rolling_grid.RollingGrid, "footprints", "footprints"),
    (rolling_grid.RollingGrid, "with_virtual", "virtual obstacles"),
    (rolling_grid.RollingGrid, "recentre", "recentre"),
    (pipeline, "govern", "governor"),
    (companion.Companion, "_record", "record"),
    (record, "constructed", "  its construction"),
    (tracker.Tracker, "predicted", "tracks predicted"),
    (lockstep.Flight, "physics", "simulator: physics and judge"),
    (autopilot.Autopilot, "advance", "  the PX4 stub's physics"),
    (lockstep.Flight, "judge", "  the judge's truth"),
    (lockstep.Flight, "event", "simulator: events (ticks included)"),
    (sensor.Sensor, "payload", "  the sensor's scans"),
    (sensor, "to_json", "    their JSON (pydantic)"),
    (lockstep.AutopilotLink, "telemetry", "  telemetry samples"),
    (flight_log.FlightLogWriter, "_write", "the log's records (pydantic, MCAP)"),
)


def timed(owner: Any, name: str, totals: list[float]) -> None:
    """Replace ``owner.name`` by itself timed: calls and seconds into ``totals``."""
    original: Callable[..., Any] = getattr(owner, name)

    @functools.wraps(original)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        began = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[0] += 1
            totals[1] += time.perf_counter() - began

    setattr(owner, name, wrapper)


def time_kernels() -> dict[str, list[float]]:
    """Every compiled kernel of the core and the simulator timed (:func:`timed`) wherever a
    module holds it, one total a kernel. Every module is imported first: a kernel compiled
    after this would find a timing wrapper where it looks for another kernel."""
    for package in ("companion.core", "sim"):
        for module in pkgutil.iter_modules(importlib.import_module(package).__path__):
            importlib.import_module(f"{package}.{module.name}")
    totals: dict[str, list[float]] = {}
    for name, module in list(sys.modules.items()):
        if name.split(".")[0] not in ("companion", "sim"):
            continue
        for attribute, value in list(vars(module).items()):
            if isinstance(value, numba.core.dispatcher.Dispatcher):
                kernel = f"{value.py_func.__module__}.{value.py_func.__name__}"
                timed(module, attribute, totals.setdefault(kernel, [0.0, 0.0]))
    return totals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument(
        "--shipped", metavar="NAMES", help="fly these shipped scenarios instead, e.g. u-trap,forest"
    )
    parser.add_argument("--kernels", action="store_true", help="time the compiled kernels too")
    options = parser.parse_args()
    kernels = time_kernels() if options.kernels else {}
    totals = {label: [0.0, 0.0] for _, _, label in STAGES}
    for owner, name, label in STAGES:
        timed(owner, name, totals[label])
    if options.shipped:
        wanted = options.shipped.split(",")
        flights = [e for e in suite.entries() if e.scenario.name in wanted]
    else:
        flights = suite.entries(seeds=options.seeds)[-options.seeds :]
    began = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        for entry in flights:
            log = Path(scratch) / f"{entry.scenario.name}.mcap"
            flight.fly(entry.scenario, entry.base, "lockstep", log, scenes=False)
    wall = time.perf_counter() - began
    ticks = totals["the core's step"][0]
    print(f"{len(flights)} flights, {ticks:.0f} ticks, {wall:.1f} s")
    for label, (calls, seconds) in totals.items():
        print(row(label, calls, seconds, ticks, wall))
    if kernels:
        calls, seconds = (sum(k[i] for k in kernels.values()) for i in (0, 1))
        print(row("compiled kernels, all of them", calls, seconds, ticks, wall))
        busiest = sorted(kernels.items(), key=lambda k: -k[1][1])[:12]
        for kernel, (calls, seconds) in busiest:
            print(row(f"  {kernel.removeprefix('companion.core.')}", calls, seconds, ticks, wall))


def row(label: str, calls: float, seconds: float, ticks: float, wall: float) -> str:
    """One stage's line: its calls, its time a call and a tick, its share of the flights."""
    return (
        f"{label:36s} calls {calls:7.0f}  a call {1e6 * seconds / max(calls, 1):7.1f} us  "
        f"a tick {1e6 * seconds / ticks:7.1f} us  of the flights {100 * seconds / wall:5.1f} %"
    )


if __name__ == "__main__":
    main()
