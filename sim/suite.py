"""The scenario suite: every scenario flown and judged, as a table, a CSV and a picture (its own
module, ``sim/suite_plot.py``).

Targets: every reachable goal reached, no collision, no stall longer than ``TARGET_STALL_S``,
mean path length within ``TARGET_RATIO`` of optimal. Lockstep flights run in ``jobs`` processes;
real-time flights one after another (their timing is the point).

A lockstep flight's log holds its records but not the scene's channels (drawing the scene was
a tenth of a forest flight's time), unless asked for; a flight that misses a target is flown
again with them, for a person to open in Foxglove: lockstep repeats a flight exactly, so it is
the same flight. A real-time flight cannot be repeated, so its log always has them.
"""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from companion.core.record import TickRecord
from companion.shell.flight_log import FlightLog
from sim import workers
from sim.flight import DEFAULT_TIMING, Mode, fly
from sim.generate import generated
from sim.scenario import SHIPPED, Scenario, load
from sim.summary import Summary, summarize

TARGET_RATIO = 1.15
TARGET_STALL_S = 3.0
"""A flight that hovers longer than this away from its goal has failed."""
COLUMNS = (
    "scenario",
    "reached",
    "collisions",
    "min_clearance_m",
    "time_s",
    "path_length_m",
    "optimal_length_m",
    "length_ratio",
    "virtual_obstacles",
    "failsafes",
    "tick_p99_ms",
    "longest_stall_s",
)


@dataclass(frozen=True)
class Entry:
    scenario: Scenario
    base: Path
    """The folder its map path is relative to."""


def entries(folder: Path | None = None, seeds: int = 0) -> list[Entry]:
    """The scenario files in ``folder`` (default: the shipped ones), then ``seeds`` generated."""
    files = sorted((folder or SHIPPED).glob("*.toml"))
    found = [Entry(load(p)[0], p.parent) for p in files]
    return found + [Entry(generated(seed), Path("/")) for seed in range(seeds)]


def _fly(
    entry: Entry,
    mode: Mode,
    logs: Path,
    instance: int,
    timing: str,
    on_tick: Callable[[FlightLog, TickRecord], None] | None = None,
    scenes: bool = True,
) -> Summary:
    path = logs / f"{entry.scenario.name}.mcap"
    flown = fly(
        entry.scenario,
        entry.base,
        mode,
        path,
        instance,
        on_tick=on_tick,
        timing=timing,
        scenes=scenes,
    )
    return summarize(flown)


def misses(s: Summary) -> list[str]:
    """The targets one flight missed (the mean length is the suite's, not a flight's)."""
    return [
        what
        for what, missed in (
            ("goal", s.reachable and not s.reached),
            ("collision", s.collisions > 0),
            ("stall", s.longest_stall_s > TARGET_STALL_S),
        )
        if missed
    ]


def _live(
    entry: Entry, done: int, total: int, progress: Callable[[int, int, str], None]
) -> Callable[[FlightLog, TickRecord], None]:
    """The running flight's line for ``progress``: its time and distance to the goal (a
    real-time flight lasts up to its time limit, too long to be silent)."""
    goal = entry.scenario.goal.position

    def tick(log: FlightLog, r: TickRecord) -> None:
        where = log.truth[-1].position if log.truth else r.position
        to_goal = f"{math.hypot(where[0] - goal[0], where[1] - goal[1]):.1f} m" if where else "-"
        progress(done, total, f"{entry.scenario.name}: {r.t:.0f} s, {to_goal} to the goal")

    return tick


def run(
    suite: list[Entry],
    mode: Mode,
    logs: Path,
    jobs: int = 2,
    progress: Callable[[int, int, str], None] | None = None,
    timing: str = DEFAULT_TIMING,
    scenes: bool = False,
) -> list[Summary]:
    """Fly every entry; each flight's log goes to ``logs/<name>.mcap``, in lockstep with the
    scene's channels if ``scenes`` or if the flight missed a target (flown again)."""
    results: list[Summary] = []

    def report(flown: Iterable[Summary]) -> None:
        for summary in flown:
            results.append(summary)
            if progress is not None:
                progress(len(results), len(suite), summary.scenario)

    lean = mode == "lockstep" and not scenes
    if mode == "realtime" or jobs <= 1:

        def live(i: int, e: Entry) -> Callable[[FlightLog, TickRecord], None] | None:
            return _live(e, i, len(suite), progress) if progress and mode == "realtime" else None

        report(_fly(e, mode, logs, i, timing, live(i, e), not lean) for i, e in enumerate(suite))
    else:
        with workers.pool(jobs) as pool:
            flown = partial(_fly, mode=mode, logs=logs, instance=0, timing=timing, scenes=not lean)
            report(pool.imap(flown, suite))
    if lean:
        for i, entry in enumerate(suite):
            if misses(results[i]):  # the same flight again, its log with the scene
                if progress is not None:
                    progress(len(suite), len(suite), f"{entry.scenario.name}: again, its scene")
                results[i] = _fly(entry, mode, logs, 0, timing)
    return results


def verdict(results: list[Summary]) -> tuple[bool, str]:
    """Whether the targets are met, and a line that says so."""
    reachable = [s for s in results if s.reachable]
    missed, collided, stalled = (
        [s.scenario for s in results if what in misses(s)]
        for what in ("goal", "collision", "stall")
    )
    ratios = [s.length_ratio for s in results if s.length_ratio is not None]
    mean = statistics.fmean(ratios) if ratios else float("nan")
    ok = not missed and not collided and not stalled and mean <= TARGET_RATIO
    line = (
        f"{sum(s.reached for s in reachable)}/{len(reachable)} reachable goals reached"
        f"{' (missed: ' + ', '.join(missed) + ')' if missed else ''}; "
        f"{sum(s.collisions for s in results)} collisions"
        f"{' (' + ', '.join(collided) + ')' if collided else ''}; "
        f"{len(stalled)} stalls over {TARGET_STALL_S:g} s"
        f"{' (' + ', '.join(stalled) + ')' if stalled else ''}; "
        f"mean length / optimal {mean:.3f} (target <= {TARGET_RATIO}): "
        f"{'targets met' if ok else 'TARGETS NOT MET'}"
    )
    return ok, line


def _cell(value: object) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, list):
        return ", ".join(value) or "-"
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.2f}"
    return str(value)


def table(results: list[Summary]) -> str:
    """A Markdown table, one row per flight."""
    head = ["scenario", "reached", "collisions", "min clearance m", "time s", "path m"]
    head += ["optimal m", "length / optimal", "escapes", "failsafes", "tick p99 ms"]
    head += ["longest stall s"]
    rows = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for s in results:
        values = s.model_dump()
        rows.append("| " + " | ".join(_cell(values[c]) for c in COLUMNS) + " |")
    return "\n".join(rows)


def write_csv(results: list[Summary], path: Path) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        for s in results:
            values = s.model_dump()
            writer.writerow(";".join(values[c]) if c == "failsafes" else values[c] for c in COLUMNS)
