"""How many times faster than real time lockstep flies the shipped scenarios.

Each scenario flown in lockstep with the suite's default timing (``realistic``) and its flight log
written as ``companion sim --lockstep`` writes it (MCAP, scenes included), ``--runs`` times; prints
the median wall time and the simulated time it covered (take-off included) for each, and their
ratio: the speed-up over real time. Run: ``python benchmarks/lockstep_speed.py``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from sim import flight
from sim.scenario import SHIPPED, load, resolve

SCENARIOS = ("u-trap", "forest", "movingai-room")


def fly_once(name: str, folder: Path) -> tuple[float, float]:
    """Wall seconds and simulated seconds of one lockstep flight of ``name``."""
    path = resolve(name)
    scenario, _ = load(path)
    began = time.perf_counter()
    log = flight.fly(scenario, path.parent, "lockstep", folder / f"{name}.mcap")
    wall = time.perf_counter() - began
    return wall, log.ticks[-1].t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument(
        "--scenario", action="append", choices=sorted(p.stem for p in SHIPPED.glob("*.toml"))
    )
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        for name in options.scenario or SCENARIOS:
            flights = [fly_once(name, Path(scratch)) for _ in range(options.runs)]
            wall = statistics.median(w for w, _ in flights)
            simulated = statistics.median(s for _, s in flights)
            print(
                f"{name}: wall {wall:.2f} s for {simulated:.1f} s simulated, "
                f"speed {simulated / wall:.1f} x real time (median of {options.runs})",
                flush=True,
            )


if __name__ == "__main__":
    main()
