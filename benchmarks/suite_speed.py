"""How long the lockstep suite takes: ``companion suite --lockstep --seeds N``, as a user runs it.

The shipped scenarios and ``--seeds`` generated ones (default 40: 47 flights, a quarter of the
issue's 207), in a process per CPU: the command's wall time, start-up, table, CSV and picture
included, the median of ``--runs``, and the size of its logs. ``benchmarks/against.py`` runs it
on two trees in turns (the command runs the code ``PYTHONPATH`` names first). Run:
``python benchmarks/suite_speed.py``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_once(seeds: int, jobs: int) -> tuple[float, float, bool, int]:
    """Wall seconds, megabytes of logs, whether the targets were met (exit status 0) and how
    many flights the CSV holds."""
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch)
        command = [sys.executable, "-m", "companion", "suite", "--lockstep"]
        command += ["--seeds", str(seeds), "--jobs", str(jobs), "--out", str(out)]
        began = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - began
        if done.returncode not in (0, 1):  # 1: flown, a target missed
            raise SystemExit(f"companion suite failed ({done.returncode}):\n{done.stderr}")
        size = sum(p.stat().st_size for p in (out / "logs").glob("*.mcap")) / 1e6
        flights = len((out / "suite.csv").read_text().splitlines()) - 1
    return wall, size, done.returncode == 0, flights


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=40)
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=len(os.sched_getaffinity(0)))
    options = parser.parse_args()
    runs = [run_once(options.seeds, options.jobs) for _ in range(options.runs)]
    print(
        f"suite of {runs[0][3]} flights in {options.jobs} processes: "
        f"wall {statistics.median(r[0] for r in runs):.1f} s (median of {options.runs}), "
        f"logs {statistics.median(r[1] for r in runs):.1f} MB, "
        f"targets {'met' if all(r[2] for r in runs) else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
