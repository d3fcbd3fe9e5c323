"""CPU of the whole daemon process while it flies: `companion run` against `python -m sim`.

Starts the simulator (u-trap, instance 33) and the daemon as separate processes, as on a drone,
and reads the daemon's user + system CPU time from /proc over 15 s of flight, from the moment
its status first says ``navigating`` (past start-up and take-off: a fixed wait once measured
start-up's imports on a busy machine); refuses to give a figure unless the daemon was still
navigating at the end (it once measured an idle daemon waiting for the wrong system id). Flies
``--runs`` times (3) and prints the median and the range (this machine's noise moved one
figure 7.3 to 10.5 % over a morning), and its parts: the event loop's thread (the core's tick,
the shell's I/O) and the other threads (MAVSDK's and Zenoh's own). Run:
``python benchmarks/daemon_cpu.py``.

``--share F`` (repeatable, needs root and a cgroup CPU controller) flies the daemon held to F of
one core, its whole process in a cgroup whose quota is F x 10 ms in every 10 ms: a smaller
computer's core, or this one shared with a camera pipeline (the issue's Raspberry Pi or Jetson
is several times slower a core). The simulator is the autopilot, another computer: never held.
Each flight goes on to its goal and prints, from the daemon's own flight log, whether it got
there and when, the tick's compute time at p50 and p99, the ticks a second while navigating
(20 and the early ones) and the longest gap between two of them (the stall guard brakes at
``control.stall_s``), each with its ratio to the first share's, flown in the same run.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from companion.shell.flight_log import FlightLog, read
from companion.shell.zenoh_session import ZenohConfig, loopback, open_session
from sim import companion_process
from sim.companion_config import companion_config
from sim.scenario import load, resolve

REPO = Path(__file__).resolve().parents[1]
INSTANCE = 33
WINDOW_S = 15.0
PERIOD_US = 10_000
"""The quota's period: short, so a share slows every tick evenly rather than stopping one of
them for most of 100 ms (the kernel's default)."""


def cpu_seconds(stat: Path) -> float:
    """User + system CPU time [s] from a process's or a thread's ``stat``."""
    fields = stat.read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_parts(pid: int) -> tuple[float, float]:
    """The process's CPU time [s] and its main thread's (the event loop's)."""
    return cpu_seconds(Path(f"/proc/{pid}/stat")), cpu_seconds(Path(f"/proc/{pid}/task/{pid}/stat"))


def daemon_state() -> str | None:
    """The daemon's mission state, asked over Zenoh (its status queryable)."""
    config = ZenohConfig(mode="client", connect=[loopback(7447 + INSTANCE)])
    with open_session(config) as session:
        for reply in session.get(f"fleet/drone{INSTANCE}/status", timeout=5.0):
            if isinstance(reply.ok, zenoh.Sample):
                return str(json.loads(reply.ok.payload.to_bytes())["state"])
    return None


@contextlib.contextmanager
def cpu_group(share: float) -> Iterator[Path]:
    """A cgroup held to ``share`` of one core (cgroup v2's ``cpu.max``, else v1's CFS quota);
    yields the file a process's pid is written to, to join it."""
    quota = round(share * PERIOD_US)  # the kernel takes 1 ms at the least: share >= 0.1
    name = f"companion-bench-{os.getpid()}"
    unified = Path("/sys/fs/cgroup")
    controllers = unified / "cgroup.subtree_control"
    if controllers.exists() and "cpu" in controllers.read_text().split():
        group = unified / name
        limits = {"cpu.max": f"{quota} {PERIOD_US}"}
    else:
        group = unified / "cpu" / name
        limits = {"cpu.cfs_period_us": str(PERIOD_US), "cpu.cfs_quota_us": str(quota)}
    try:
        group.mkdir()
        for file, value in limits.items():
            (group / file).write_text(value)
    except OSError as exc:
        raise SystemExit(f"--share needs root and a cgroup CPU controller: {exc}") from None
    try:
        yield group / "cgroup.procs"
    finally:
        group.rmdir()  # empty again: the daemon has exited


def joining(procs: Path) -> Callable[[], None]:
    """The daemon's first act, before it runs anything: join the group."""

    def join() -> None:
        procs.write_text(str(os.getpid()))

    return join


def flown_share(daemon: subprocess.Popen[bytes]) -> tuple[float, float]:
    """The daemon's CPU [% of a core] over ``WINDOW_S`` of navigating, and its event loop's."""
    deadline = time.monotonic() + 120.0
    while daemon_state() != "navigating":  # start-up and take-off
        if time.monotonic() > deadline or daemon.poll() is not None:
            raise SystemExit("the daemon never started navigating: no figure")
        time.sleep(0.2)
    before, began = cpu_parts(daemon.pid), time.monotonic()
    time.sleep(WINDOW_S)
    after, elapsed = cpu_parts(daemon.pid), time.monotonic() - began
    state = daemon_state()
    if state != "navigating":  # an idle daemon's CPU is not the figure
        raise SystemExit(f"the daemon was not flying at the end but {state!r}: no figure")
    whole, loop = (100.0 * (a - b) / elapsed for a, b in zip(after, before, strict=True))
    return whole, loop


def fly(share: float | None) -> dict[str, float]:
    """One flight of the U-trap, the daemon's CPU over the window; with ``share``, the daemon
    held to it, flown on to the goal (or the scenario's time limit) and judged by its log."""
    scenario, _ = load(resolve("u-trap"))
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim", "u-trap", "--instance", str(INSTANCE)],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
    )
    try:
        with tempfile.TemporaryDirectory() as scratch, contextlib.ExitStack() as stack:
            flights = Path(scratch) / "flights"  # its log, for a held daemon's figures
            log = {"enabled": share is not None, "folder": str(flights)}
            config = companion_config(scenario, INSTANCE, loopback(7447 + INSTANCE), log=log)
            popen: dict[str, Any] = {}
            if share is not None:
                popen["preexec_fn"] = joining(stack.enter_context(cpu_group(share)))
            with companion_process.running(
                config, Path(scratch), "--log-level", "WARNING", **popen
            ) as daemon:
                figures = dict(zip(("cpu", "loop"), flown_share(daemon), strict=True))
                deadline = time.monotonic() + scenario.time_limit_s
                while share is not None and time.monotonic() < deadline:
                    if daemon_state() != "navigating":  # holding at the goal, or worse
                        break
                    time.sleep(0.2)
            if share is not None:
                figures |= flight_figures(read(next(flights.glob("*.mcap"))))
        return figures
    finally:  # after the daemon, which brakes and holds the vehicle on its way out
        companion_process.stop(sim)


def flight_figures(log: FlightLog) -> dict[str, float]:
    """From the daemon's flight log: reached (1 or 0) and when, the navigating ticks' compute
    time [ms] at p50 and p99, their rate [Hz] and the longest gap between two [ms]."""
    ticks = [r for r in log.ticks if r.state == "navigating"]
    t = np.array([r.t for r in ticks])
    ms = np.array([r.tick_ms for r in ticks])
    reached = [r.t for r in log.ticks if r.reached]
    p50, p99 = np.percentile(ms, [50, 99])
    return {
        "reached": float(bool(reached)),
        "time": (reached[0] if reached else t[-1]) - t[0],
        "p50": float(p50),
        "p99": float(p99),
        "rate": (len(t) - 1) / (t[-1] - t[0]),
        "gap": float(np.diff(t).max() * 1e3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--share", type=float, action="append", metavar="F", help="of one core, 0.1-1"
    )
    parser.add_argument("--runs", type=int, default=3, help="flights for the plain figure")
    options = parser.parse_args()
    if not options.share:
        runs = [fly(None) for _ in range(options.runs)]
        parts = [(r["cpu"], r["loop"], r["cpu"] - r["loop"]) for r in runs]
        whole, loop, other = (statistics.median(column) for column in zip(*parts, strict=True))
        low, high = min(p[0] for p in parts), max(p[0] for p in parts)
        print(
            f"daemon process CPU over {WINDOW_S:.0f} s of flight at 20 Hz: {whole:.1f} % of one "
            f"core (median of {options.runs}, {low:.1f}-{high:.1f}; target 10 %): the event "
            f"loop's thread {loop:.1f} %, the other threads {other:.1f} %"
        )
        return
    if not all(0.1 <= s <= 1.0 for s in options.share):
        raise SystemExit("--share F: a fraction of one core, 0.1 to 1")
    first: dict[str, float] = {}
    for share in options.share:
        f = fly(share)
        first = first or f
        ratio = {k: f[k] / first[k] if first[k] else float("nan") for k in f}
        print(
            f"share {100 * share:.0f} %: reached {'yes' if f['reached'] else 'NO'} in "
            f"time {f['time']:.1f} s; tick p50 {f['p50']:.2f} ms ({ratio['p50']:.2f}), "
            f"p99 {f['p99']:.2f} ms ({ratio['p99']:.2f}); rate {f['rate']:.1f} Hz, "
            f"gap {f['gap']:.0f} ms ({ratio['gap']:.2f}); cpu {f['cpu']:.1f} % of one core",
            flush=True,
        )


if __name__ == "__main__":
    main()
