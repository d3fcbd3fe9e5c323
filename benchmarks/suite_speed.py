"""How long the lockstep suite takes, as ``companion suite --lockstep --seeds N`` runs it.

The shipped scenarios and ``--seeds`` generated ones (default 40: 47 flights, a quarter of the
issue's 207), flown in a process per CPU, then their CSV and picture: the wall time from the
first scenario loaded to the picture written, the median of ``--runs``, and the size of the
logs. ``benchmarks/against.py`` runs it on two trees in turns. Run:
``python benchmarks/suite_speed.py``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from sim import suite


def run_once(seeds: int, jobs: int) -> tuple[float, float, bool]:
    """Wall seconds, megabytes of logs and whether the targets were met."""
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch)
        began = time.perf_counter()
        results = suite.run(suite.entries(None, seeds), "lockstep", out / "logs", jobs)
        met, line = suite.verdict(results)
        suite.write_csv(results, out / "suite.csv")
        suite.plot_suite(results, out / "suite.png", line)
        wall = time.perf_counter() - began
        size = sum(p.stat().st_size for p in (out / "logs").glob("*.mcap")) / 1e6
    return wall, size, met


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=40)
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=len(os.sched_getaffinity(0)))
    options = parser.parse_args()
    runs = [run_once(options.seeds, options.jobs) for _ in range(options.runs)]
    print(
        f"suite of {options.seeds + len(suite.entries())} flights in {options.jobs} processes: "
        f"wall {statistics.median(w for w, _, _ in runs):.1f} s (median of {options.runs}), "
        f"logs {statistics.median(s for _, s, _ in runs):.1f} MB, "
        f"targets {'met' if all(m for _, _, m in runs) else 'NOT met'}"
    )


if __name__ == "__main__":  # spawned workers import this module: they must not run it
    main()
