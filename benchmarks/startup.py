"""How long ``companion`` takes to start: the help, a sub-command's, a plan, a one-flight suite.

Each command run ``--runs`` times in a fresh process, in turns, as a user types it; prints the
median wall time of each. On a small computer a core several times slower makes every second
here several. ``benchmarks/against.py`` runs it on two trees (the commands run the code
``PYTHONPATH`` names first). Run: ``python benchmarks/startup.py``.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sim.scenario import SHIPPED


def commands(scratch: Path) -> dict[str, list[str]]:
    """What is timed, by label: the one-flight suite flies the paper's example in lockstep."""
    one = scratch / "one"
    one.mkdir()
    shutil.copy(SHIPPED / "paper-example.toml", one)
    return {
        "help": ["--help"],
        "sim_help": ["sim", "--help"],
        "run_help": ["run", "--help"],
        "plan_paper": ["plan", "--example", "paper"],
        "suite_of_one": ["suite", "--lockstep", "--scenarios", str(one), "--out", str(scratch)],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        timed = commands(Path(folder))
        walls: dict[str, list[float]] = {label: [] for label in timed}
        for _ in range(options.runs):
            for label, argv in timed.items():
                began = time.perf_counter()
                subprocess.run(
                    [sys.executable, "-m", "companion", *argv], check=True, capture_output=True
                )
                walls[label].append(time.perf_counter() - began)
    for label, times in walls.items():
        print(f"{label}: {statistics.median(times):.3f} s (median of {options.runs})")


if __name__ == "__main__":
    main()
