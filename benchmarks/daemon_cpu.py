"""CPU of the whole daemon process while it flies: `companion run` against `python -m sim`.

Starts the simulator (u-trap, instance 33) and the daemon as separate processes, as on a drone,
and reads the daemon's user + system CPU time from /proc over 15 s of flight, from the moment
its status first says ``navigating`` (past start-up and take-off: a fixed wait once measured
start-up's imports on a busy machine); refuses to give a figure unless the daemon was still
navigating at the end (it once measured an idle daemon waiting for the wrong system id). Run:
``python benchmarks/daemon_cpu.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh

from companion.shell.zenoh_session import ZenohConfig, loopback, open_session
from sim import companion_process
from sim.companion_config import companion_config
from sim.scenario import load, resolve

REPO = Path(__file__).resolve().parents[1]
INSTANCE = 33
WINDOW_S = 15.0


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def daemon_state() -> str | None:
    """The daemon's mission state, asked over Zenoh (its status queryable)."""
    config = ZenohConfig(mode="client", connect=[loopback(7447 + INSTANCE)])
    with open_session(config) as session:
        for reply in session.get(f"fleet/drone{INSTANCE}/status", timeout=5.0):
            if isinstance(reply.ok, zenoh.Sample):
                return str(json.loads(reply.ok.payload.to_bytes())["state"])
    return None


def main() -> None:
    scenario, _ = load(resolve("u-trap"))
    config = companion_config(scenario, INSTANCE, loopback(7447 + INSTANCE))
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim", "u-trap", "--instance", str(INSTANCE)],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
    )
    try:
        with (
            tempfile.TemporaryDirectory() as scratch,
            companion_process.running(config, Path(scratch), "--log-level", "WARNING") as daemon,
        ):
            share = flown_share(daemon)
        print(
            f"daemon process CPU over {WINDOW_S:.0f} s of flight at 20 Hz: {share:.1f} % of one "
            "core (target 10 %)"
        )
    finally:  # after the daemon, which brakes and holds the vehicle on its way out
        companion_process.stop(sim)


def flown_share(daemon: subprocess.Popen[bytes]) -> float:
    """The daemon's CPU [% of a core] over ``WINDOW_S`` of navigating."""
    deadline = time.monotonic() + 120.0
    while daemon_state() != "navigating":  # start-up and take-off
        if time.monotonic() > deadline or daemon.poll() is not None:
            raise SystemExit("the daemon never started navigating: no figure")
        time.sleep(0.2)
    before, began = cpu_seconds(daemon.pid), time.monotonic()
    time.sleep(WINDOW_S)
    used = cpu_seconds(daemon.pid) - before
    share = 100.0 * used / (time.monotonic() - began)
    state = daemon_state()
    if state != "navigating":  # an idle daemon's CPU is not the figure
        raise SystemExit(f"the daemon was not flying at the end but {state!r}: no figure")
    return share


if __name__ == "__main__":
    main()
