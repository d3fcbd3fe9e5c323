"""How many times faster than real time lockstep flies the shipped scenarios.

Each scenario flown in lockstep with the suite's default timing (``realistic``) and its flight log
written as ``companion sim --lockstep`` writes it (MCAP, scenes included; ``--no-scenes``: as
``companion suite --lockstep`` does, the records alone), ``--runs`` times; prints
the median wall time and the simulated time it covered (take-off included) for each, and their
ratio: the speed-up over real time; the core's tick (its step and the setpoint's hand-over,
the flight log's ``tick_ms``) at the median and the 99th percentile over every run's ticks; and
``core_only``, the speed-up if the core's steps were all the time took (the simulator, the
judge and the log free): the ceiling the core itself puts on lockstep.
Run: ``python benchmarks/lockstep_speed.py``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from sim import flight
from sim.scenario import SHIPPED, load, resolve

SCENARIOS = ("u-trap", "forest", "movingai-room")


def fly_once(name: str, folder: Path, scenes: bool) -> tuple[float, float, list[float]]:
    """Wall seconds, simulated seconds and the tick times [ms] of one lockstep flight of
    ``name``."""
    path = resolve(name)
    scenario, _ = load(path)
    began = time.perf_counter()
    log = flight.fly(scenario, path.parent, "lockstep", folder / f"{name}.mcap", scenes=scenes)
    wall = time.perf_counter() - began
    return wall, log.ticks[-1].t, [r.tick_ms for r in log.ticks]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--no-scenes", action="store_true", help="the log as the suite writes it")
    parser.add_argument(
        "--scenario", action="append", choices=sorted(p.stem for p in SHIPPED.glob("*.toml"))
    )
    options = parser.parse_args()
    scenes = not options.no_scenes
    with tempfile.TemporaryDirectory() as scratch:
        for name in options.scenario or SCENARIOS:
            flights = [fly_once(name, Path(scratch), scenes) for _ in range(options.runs)]
            wall = statistics.median(w for w, _, _ in flights)
            simulated = statistics.median(s for _, s, _ in flights)
            ticks = np.concatenate([t for _, _, t in flights])
            p50, p99 = np.percentile(ticks, [50, 99])
            stepping = statistics.median(sum(t) / 1000 for _, _, t in flights)
            print(
                f"{name}: wall {wall:.2f} s for {simulated:.1f} s simulated, "
                f"speed {simulated / wall:.1f} x real time (median of {options.runs}); "
                f"tick p50 {p50:.2f} ms, tick_p99 {p99:.2f} ms; "
                f"core_only {simulated / stepping:.1f} x (the core's steps alone, "
                f"{100 * stepping / wall:.0f} % of the wall)",
                flush=True,
            )


if __name__ == "__main__":
    main()
