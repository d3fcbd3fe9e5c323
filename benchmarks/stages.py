"""Where a lockstep tick's time goes, stage by stage: the suite's generated flights, each stage
of the core's step (and the simulator's around it) timed where it is called.

Flies ``--seeds`` of the suite's generated scenarios (``sim/generate.py``) in lockstep as the
suite does (``realistic`` timing, the records alone) and prints, for each stage, its calls, its
mean time a call and a tick, and its share of the flights' time. A stage's time includes the
stages inside it (the navigator holds the descent), and the timing wrapper costs about a
microsecond a call, so the small stages read a little high. ``--shipped u-trap,forest`` flies
shipped scenarios instead. A stage's share of the flights holds still where the machine's noise
moves every figure: the share of a stage a change did not touch tells how far the rest moved.
The profile of the fifteenth round of issue 19 (``docs/speed.md``) came from this. Run:
``python benchmarks/stages.py``.
"""

from __future__ import annotations

import argparse
import functools
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from companion.core import companion, descent, ingest, navigator, pipeline, rolling_grid, tracker
from sim import flight, lockstep, suite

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
    (tracker.Tracker, "update", "  tracker"),
    (rolling_grid.RollingGrid, "occupancy", "occupancy"),
    (rolling_grid.RollingGrid, "footprints", "footprints"),
    (rolling_grid.RollingGrid, "with_virtual", "virtual obstacles"),
    (rolling_grid.RollingGrid, "recentre", "recentre"),
    (pipeline, "govern", "governor"),
    (companion.Companion, "_record", "record"),
    (tracker.Tracker, "predicted", "tracks predicted"),
    (lockstep.Flight, "physics", "simulator: physics and judge"),
    (lockstep.Flight, "event", "simulator: events (ticks included)"),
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument(
        "--shipped", metavar="NAMES", help="fly these shipped scenarios instead, e.g. u-trap,forest"
    )
    options = parser.parse_args()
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
        print(
            f"{label:36s} calls {calls:7.0f}  a call {1e6 * seconds / max(calls, 1):7.1f} us  "
            f"a tick {1e6 * seconds / ticks:7.1f} us  of the flights {100 * seconds / wall:5.1f} %"
        )


if __name__ == "__main__":
    main()
