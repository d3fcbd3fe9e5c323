"""Soak: ``companion run`` (its own process, real MAVSDK, real Zenoh) flying a patrol for a long
time under a steady flood of valid and invalid reports and of sources coming and going.

Prints, every minute and at the end: the daemon's memory against its value after the first
minute, the longest gap between its systemd watchdog pings (``NOTIFY_SOCKET`` is this script's
socket; a gap beyond ``WatchdogSec=5`` is a miss) and the setpoint rate the autopilot received.
Memory is the resident size (``VmRSS``) and, apart, its two kinds: the process's own pages
(``RssAnon``: a leak grows these) and the shared-memory pages it has mapped (``RssShmem``):
Zenoh carries a payload of 3 kB or more between processes on one host in shared memory, the
sender's pool of 16 MB segments, which the receiver maps and touches as the pool turns over (the
flood's 5 kB junk does), so that part grows by steps to the pools' size and stops. Targets
(issues 17, 19): memory growth < 5 % after the first minute, 0 watchdog misses, >= 19.5
setpoints/s.

    .venv/bin/python benchmarks/soak.py --minutes 60
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from companion.core.wire import DetectedObject, ObstacleReport
from companion.shell.zenoh_session import ZenohConfig, free_local_port, loopback, open_session
from sim import companion_process
from sim.app import SimOptions
from sim.companion_config import companion_config
from sim.realtime import SimThread
from sim.scenario import load, resolve

INSTANCE = 35
WATCHDOG_S = 5.0
WARM_UP_S = 300.0
"""The setpoint rate is counted from then: take-off and the first legs are not its figure."""
MEMORY = ("VmRSS", "RssAnon", "RssShmem")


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


def memory_mb(pid: int) -> dict[str, float]:
    """The daemon's resident size and its kinds (:data:`MEMORY`) from ``/proc`` [MB]."""
    found = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in MEMORY:
            found[key] = int(value.split()[0]) / 1024
    return found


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
        watchdog = Watchdog(Path(folder))
        daemon = companion_process.start(
            config,
            Path(folder),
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
        first: dict[str, float] = {}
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
                rate.sample(autopilot, counting=now - began >= warm_up)
                time.sleep(1.0)
                if now >= next_line:
                    next_line += 60.0
                    first = first or memory_mb(daemon.pid)
                    line(now - began, daemon.pid, first, watchdog, autopilot, rate)
            line(now - began, daemon.pid, first, watchdog, autopilot, rate)
            last = memory_mb(daemon.pid)
            growth = {k: (last[k] - first[k]) / first[k] * 100 for k in ("VmRSS", "RssAnon")}
            print(
                f"result: since the first minute, resident {growth['VmRSS']:+.1f} %, the "
                f"process's own {growth['RssAnon']:+.1f} % (target < 5 %; shared "
                f"{first['RssShmem']:.1f} -> {last['RssShmem']:.1f} MB), "
                f"watchdog misses {watchdog.misses} (longest gap {watchdog.longest:.2f} s), "
                f"setpoints {rate.per_s:.2f}/s in OFFBOARD (target >= 19.5), legs flown {leg}, "
                f"puts {counts['valid']} valid + {counts['invalid']} invalid"
            )
        finally:
            stop.set()
            flooder.join(timeout=5)
            gcs.close()
            companion_process.stop(daemon)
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
            if reply.ok is not None:  # an error reply (a timeout under load) is no sample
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
    elapsed: float,
    pid: int,
    first: dict[str, float],
    watchdog: Watchdog,
    autopilot: Any,
    rate: Rate,
) -> None:
    now = memory_mb(pid)
    print(
        f"{elapsed / 60:5.1f} min  rss {now['VmRSS']:6.1f} MB (own {now['RssAnon']:6.1f}, "
        f"shared {now['RssShmem']:5.1f}; first minute {first['VmRSS']:6.1f}, own "
        f"{first['RssAnon']:6.1f})  "
        f"watchdog longest gap {watchdog.longest:.2f} s, misses {watchdog.misses}  "
        f"setpoints {rate.per_s:.2f}/s  mode {autopilot.mode_name}",
        flush=True,
    )


if __name__ == "__main__":
    main()
