"""Soak: ``companion run`` (its own process, real MAVSDK, real Zenoh) flying a patrol for a long
time under a steady flood of valid and invalid reports and of sources coming and going.

Prints, every minute and at the end: the daemon's resident memory against its value after the
warm-up, the longest gap between its systemd watchdog pings (``NOTIFY_SOCKET`` is this script's
socket; a gap beyond ``WatchdogSec=5`` is a miss) and the setpoint rate the autopilot received.
Targets (issue 17): memory growth < 5 % after warm-up, 0 watchdog misses, >= 19.5 setpoints/s.

    .venv/bin/python benchmarks/soak.py --minutes 30
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from companion.core.wire import DetectedObject, ObstacleReport
from companion.shell.config import as_toml
from companion.shell.zenoh_session import ZenohConfig, free_local_port, loopback, open_session
from sim.app import SimOptions
from sim.companion_config import companion_config
from sim.realtime import SimThread
from sim.scenario import load, resolve

INSTANCE = 31
WATCHDOG_S = 5.0
WARM_UP_S = 300.0
"""Measured: resident memory settles within the first 4 minutes (182 MB at 2 min, 208 MB at 4,
flat from then on for the rest of 30 minutes): the allocator's arenas, MAVSDK's and Zenoh's
buffers reaching their working size on the first legs."""


class Watchdog:
    """The systemd side of ``sd_notify``: a datagram socket, the gaps between WATCHDOG pings."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / "notify"
        self.socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.socket.bind(str(self.path))
        self.socket.settimeout(0.5)
        self.last = math.nan
        self.longest = 0.0
        self.misses = 0
        self.stop = threading.Event()
        threading.Thread(target=self._listen, daemon=True).start()

    def _listen(self) -> None:
        while not self.stop.is_set():
            try:
                message = self.socket.recv(256)
            except TimeoutError:
                continue
            if b"WATCHDOG=1" in message:
                now = time.monotonic()
                if not math.isnan(self.last):
                    gap = now - self.last
                    self.longest = max(self.longest, gap)
                    self.misses += gap > WATCHDOG_S
                self.last = now


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return math.nan


def flood(endpoint: str, prefix: str, stop: threading.Event, counts: dict[str, int]) -> None:
    """Valid reports from sources that come and go, junk, and reports that must be rejected."""
    session = open_session(ZenohConfig(mode="client", connect=[endpoint]))
    k = 0
    try:
        while not stop.is_set():
            source = f"guest{k // 200 % 50}"  # a new source every 200 reports, 50 names in turn
            if k % 200 == 0:
                token = session.liveliness().declare_token(f"{prefix}/obstacles/{source}")
            far = DetectedObject(position_m=(500.0 + k % 7, 500.0), size_m=(1.0, 1.0))
            report = ObstacleReport(source=source, seq=k, stamp_s=time.time(), objects=(far,))
            session.put(f"{prefix}/obstacles/{source}", report.to_json())
            session.put(f"{prefix}/obstacles/junk{k % 1000}", b"{not json")
            session.put(f"{prefix}/obstacles/{source}", b"[" * 5000)
            counts["valid"] += 1
            counts["invalid"] += 2
            if k % 200 == 199:
                token.undeclare()
            k += 1
            time.sleep(0.005)  # ~200 valid and ~400 invalid puts per second
    finally:
        session.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    args = parser.parse_args()
    duration = args.minutes * 60.0
    warm_up = min(WARM_UP_S, duration / 4)
    scenario, world = load(resolve("forest"))
    endpoint = loopback(free_local_port())
    with (
        tempfile.TemporaryDirectory() as folder,
        SimThread(SimOptions(INSTANCE, ZenohConfig(listen=[endpoint])), scenario, world) as sim,
    ):
        config = companion_config(scenario, INSTANCE, endpoint)
        path = Path(folder) / "companion.toml"
        path.write_text(as_toml(config))
        watchdog = Watchdog(Path(folder))
        daemon = subprocess.Popen(
            [sys.executable, "-m", "companion", "run", "--config", str(path)],
            env=os.environ | {"NOTIFY_SOCKET": str(watchdog.path)},
            stderr=subprocess.DEVNULL,
        )
        autopilot = sim.server.autopilot
        prefix = f"{config.vehicle.prefix}/{config.vehicle.id}"
        stop, counts = threading.Event(), {"valid": 0, "invalid": 0}
        flooder = threading.Thread(target=flood, args=(endpoint, prefix, stop, counts))
        gcs = open_session(ZenohConfig(mode="client", connect=[endpoint]))
        patrol = (scenario.goal.position, scenario.vehicle.start)
        began = time.monotonic()
        baseline = math.nan
        rate = Rate(gcs, f"{prefix}/status")
        leg, next_line = 0, began + 60.0
        try:
            flooder.start()
            while (now := time.monotonic()) - began < duration:
                position = autopilot.state.position[:2]
                if math.dist(position, patrol[leg % 2]) < 1.0:  # reached: fly the other way
                    leg += 1
                    goal = json.dumps({"position": list(patrol[leg % 2])}).encode()
                    gcs.put(f"{prefix}/cmd/gcs/goal", goal)
                if math.isnan(baseline) and now - began >= warm_up:
                    baseline = rss_mb(daemon.pid)
                rate.sample(autopilot, counting=not math.isnan(baseline))
                time.sleep(1.0)
                if now >= next_line:
                    next_line += 60.0
                    line(now - began, daemon.pid, baseline, watchdog, autopilot, rate)
            line(now - began, daemon.pid, baseline, watchdog, autopilot, rate)
            growth = (rss_mb(daemon.pid) - baseline) / baseline * 100
            print(
                f"result: memory growth {growth:+.1f} % after warm-up (target < 5 %), "
                f"watchdog misses {watchdog.misses} (longest gap {watchdog.longest:.2f} s), "
                f"setpoints {rate.per_s:.2f}/s in OFFBOARD (target >= 19.5), legs flown {leg}, "
                f"puts {counts['valid']} valid + {counts['invalid']} invalid"
            )
        finally:
            stop.set()
            flooder.join(timeout=5)
            gcs.close()
            daemon.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                daemon.wait(timeout=15)
            watchdog.stop.set()


class Rate:
    """Setpoints the daemon sent per second, over the seconds the autopilot was in OFFBOARD
    from one sample to the next (between legs the companion holds, and streams nothing)."""

    def __init__(self, gcs: zenoh.Session, key: str) -> None:
        self.gcs, self.key = gcs, key
        self.count, self.seconds = 0, 0.0
        self.last: tuple[float, int, bool] | None = None

    def sent(self) -> int | None:
        for reply in self.gcs.get(self.key, timeout=2.0):
            return int(json.loads(reply.ok.payload.to_bytes())["shell"]["setpoints"])
        return None

    def sample(self, autopilot: Any, counting: bool) -> None:
        offboard = autopilot.mode_name == "OFFBOARD"
        now, total = time.monotonic(), self.sent()
        if total is None:
            self.last = None
            return
        if counting and self.last is not None and self.last[2] and offboard:
            self.count += total - self.last[1]
            self.seconds += now - self.last[0]
        self.last = (now, total, offboard)

    @property
    def per_s(self) -> float:
        return self.count / self.seconds if self.seconds else math.nan


def line(
    elapsed: float, pid: int, baseline: float, watchdog: Watchdog, autopilot: Any, rate: Rate
) -> None:
    print(
        f"{elapsed / 60:5.1f} min  rss {rss_mb(pid):6.1f} MB (after warm-up {baseline:6.1f})  "
        f"watchdog longest gap {watchdog.longest:.2f} s, misses {watchdog.misses}  "
        f"setpoints {rate.per_s:.2f}/s  mode {autopilot.mode_name}",
        flush=True,
    )


if __name__ == "__main__":
    main()
