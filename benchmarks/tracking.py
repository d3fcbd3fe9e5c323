"""Tracker accuracy against ground truth, its step time, and ingest over real Zenoh.

1. Accuracy: constant-velocity targets seen by the simulator's sensor (noise, dropout, false
   alarms) at 10 Hz for 30 s: position and velocity RMSE of confirmed tracks, false tracks and
   missed targets per scan, identity switches. Median over seeds.
2. Crossing: two targets crossing at 1 m/s, 0.1 m noise: identity switches, with and without
   the velocity the sensor reports.
3. Step time: 100 tracks and 100 detections per step, median and p99: a scan fused and every
   track predicted to now, as the daemon's tick asks (``update``, then ``predicted``).
4. Ingest: 10,000 objects per second (100 reports/s of 100 objects, then 1000 of 10) put by
   another process through a router on 127.0.0.1 into ingest and the tracker; put-to-tracker
   latency.

Run: ``python benchmarks/tracking.py`` (``--step``: the step time alone).
"""

from __future__ import annotations

import asyncio
import gc
import statistics
import sys
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from companion.core.ingest import Ingest
from companion.core.perception import Perception
from companion.core.tracker import Tracker
from companion.core.wire import DetectedObject, ObstacleReport
from companion.shell.zenoh_link import Keys, ZenohLink
from companion.shell.zenoh_session import ZenohConfig, open_session
from sim.scenario import SensorSpec
from sim.sensor import Sensor
from sim.world import Cylinder, World

MATCH_M = 2.0


@dataclass
class Accuracy:
    position_rmse: float
    velocity_rmse: float
    false_per_scan: float
    missed_per_scan: float
    switches: int


def accuracy(seed: int, noise: float = 0.2, dropout: float = 0.1, clutter: float = 1.0) -> Accuracy:
    rng = np.random.default_rng(seed)
    targets = [
        Cylinder(
            (float(rng.uniform(-20, 20)), float(rng.uniform(-20, 20))),
            0.5,
            (float(rng.uniform(-1.5, 1.5)), float(rng.uniform(-1.5, 1.5))),
        )
        for _ in range(8)
    ]
    sensor = Sensor(
        World(tuple(targets)),
        SensorSpec(
            range_m=60.0, noise_m=noise, dropout=dropout, false_alarm_rate=clutter, seed=seed
        ),
    )
    tracker = Tracker()
    pos_err, vel_err, false, missed, owner, switches = [], [], [], [], {}, 0
    for k in range(300):
        t = 0.1 * k
        estimates = tracker.step([sensor.scan((0.0, 0.0), 0.0, t, t)], t)
        if k < 20:
            continue  # warm-up: tracks are still being confirmed
        confirmed = [e for e in estimates if e.confirmed]
        truth = np.array([c.center_at(t) for c in targets])
        seen = np.array([e.position_m for e in confirmed]).reshape(-1, 2)
        d = np.hypot(*(truth[:, None, :] - seen[None, :, :]).transpose(2, 0, 1))
        rows, cols = linear_sum_assignment(np.where(d < MATCH_M, d, 1e6)) if d.size else ([], [])
        pairs = [(r, c) for r, c in zip(rows, cols, strict=True) if d[r, c] < MATCH_M]
        for r, c in pairs:
            pos_err.append(d[r, c] ** 2)
            vel_err.append(
                float(
                    np.sum(
                        (np.array(confirmed[c].velocity_mps) - np.array(targets[r].velocity)) ** 2
                    )
                )
            )
            if r in owner and owner[r] != confirmed[c].id:
                switches += 1
            owner[r] = confirmed[c].id
        false.append(len(confirmed) - len(pairs))
        missed.append(len(targets) - len(pairs))
    return Accuracy(
        float(np.sqrt(np.mean(pos_err))),
        float(np.sqrt(np.mean(vel_err))),
        float(np.mean(false)),
        float(np.mean(missed)),
        switches,
    )


def crossing_switch(seed: int, with_velocity: bool) -> bool:
    """Two targets cross at 1 m/s with 0.1 m noise: does the track following A 2 s before the
    crossing still follow it 2 s after?"""
    rng = np.random.default_rng(seed)
    tracker, ids = Tracker(), []
    for k in range(200):
        t = 0.1 * k
        a, b = np.array([t - 10.0, 0.0]), np.array([0.0, t - 10.0])
        objects = tuple(
            DetectedObject(
                position_m=tuple(p + rng.normal(0.0, 0.1, 2)),
                size_m=(1.0, 1.0),
                covariance_m2=((0.01, 0.0), (0.0, 0.01)),
                velocity_mps=tuple(np.array(v) + rng.normal(0.0, 0.1, 2))
                if with_velocity
                else None,
            )
            for p, v in ((a, (1.0, 0.0)), (b, (0.0, 1.0)))
        )
        report = ObstacleReport(source="s", seq=k, stamp_s=t, objects=objects)
        confirmed = [e for e in tracker.step([report], t) if e.confirmed]
        if k in (80, 120):
            nearest = min(confirmed, key=lambda e: float(np.hypot(*(np.array(e.position_m) - a))))
            ids.append(nearest.id)
    return ids[0] != ids[1]


def step_times(seed: int) -> list[float]:
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-50, 50, (100, 2))

    def scan(k: int) -> ObstacleReport:
        noisy = centres + rng.normal(0.0, 0.05, centres.shape)
        return ObstacleReport(
            source="s",
            seq=k,
            stamp_s=0.1 * k,
            objects=tuple(
                DetectedObject(position_m=(float(n), float(e)), size_m=(1.0, 1.0)) for n, e in noisy
            ),
        )

    tracker = Tracker()
    for k in range(5):
        tracker.step([scan(k)], 0.1 * k)
    scans = [scan(k) for k in range(5, 205)]
    times = []
    for k, report in enumerate(scans, start=5):
        began = time.perf_counter()
        tracker.update([report], 0.1 * k)
        tracker.predicted(0.1 * k)
        times.append((time.perf_counter() - began) * 1e3)
    assert len(tracker.tracks) == 100
    return times


def flood(endpoint: str, seconds: float, rate_hz: float, objects: int) -> None:
    """The publishing side, in its own process (as a sensor is): stamped reports at a rate."""
    keys = Keys("fleet", "bench")
    session = open_session(ZenohConfig(mode="client", connect=[endpoint]))
    publisher = session.declare_publisher(keys.obstacles_from("flood"))
    rng = np.random.default_rng(0)
    centres = rng.uniform(-50, 50, (objects, 2))
    start = time.monotonic()
    for seq in range(round(seconds * rate_hz)):
        noisy = centres + rng.normal(0.0, 0.05, centres.shape)
        objs = tuple(
            DetectedObject(position_m=(float(n), float(e)), size_m=(1.0, 1.0)) for n, e in noisy
        )
        report = ObstacleReport(source="flood", seq=seq, stamp_s=time.time(), objects=objs)
        publisher.put(report.to_json())
        time.sleep(max(0.0, start + (seq + 1) / rate_hz - time.monotonic()))
    publisher.undeclare()
    session.close()


async def ingest_latency(
    rate_hz: float, objects: int, seconds: float = 3.0
) -> tuple[list[float], int]:
    """Put-to-tracker latency [ms] of each batch's newest report, from another process; and how
    many reports were dropped or superseded."""
    endpoint = "tcp/127.0.0.1:17447"
    keys = Keys("fleet", "bench")
    router = open_session(ZenohConfig(mode="router", listen=[endpoint]))
    link = await ZenohLink.open(ZenohConfig(mode="client", connect=[endpoint]), keys)
    perception = Perception(Ingest(), Tracker())
    latencies: list[float] = []

    def deliver(items: list[tuple[str, bytes, float]]) -> None:
        perception.take([(Keys.last(k), p, at) for k, p, at, _ in items], time.time())
        done = time.time()  # the newest report of the batch is in the tracker now
        fused = max((t.last_update for t in perception.tracker.tracks), default=done)
        latencies.append((done - fused) * 1e3)

    link.subscribe(keys.obstacles, deliver)
    child = await asyncio.create_subprocess_exec(
        sys.executable, __file__, "--flood", endpoint, str(seconds), str(rate_hz), str(objects)
    )
    await child.wait()
    await asyncio.sleep(0.2)  # the last reports in flight
    dropped = link.dropped + perception.superseded
    await link.close()
    router.close()
    return latencies, dropped


def step_time() -> None:
    gc.freeze()  # as the daemon does once it is up
    medians, p99s = [], []
    for seed in range(3):
        times = step_times(seed)
        medians.append(statistics.median(times))
        p99s.append(float(np.percentile(times, 99)))
    print(
        f"step, 100 tracks x 100 detections: median {statistics.median(medians):.2f} ms, "
        f"p99 {statistics.median(p99s):.2f} ms (median of 3 runs of 200 steps)"
    )


def main() -> None:
    runs = [accuracy(seed) for seed in range(5)]
    print(
        "accuracy: 8 targets at up to 1.5 m/s, noise 0.2 m, dropout 10 %, 1 false alarm/scan, "
        "10 Hz, 30 s; median of 5 seeds"
    )
    for name in ("position_rmse", "velocity_rmse", "false_per_scan", "missed_per_scan", "switches"):
        print(f"  {name:<16} {statistics.median(getattr(r, name) for r in runs):8.3f}")
    for with_velocity in (True, False):
        switches = sum(crossing_switch(seed, with_velocity) for seed in range(200))
        kind = "with the reported velocity" if with_velocity else "positions only"
        print(f"crossing at 1 m/s, 0.1 m noise, {kind}: an id switch in {switches} of 200 seeds")
    step_time()
    for rate, size in ((100.0, 100), (1000.0, 10)):
        latencies, dropped = asyncio.run(ingest_latency(rate, size))
        print(
            f"ingest over Zenoh, {rate:.0f} reports/s of {size} objects ({rate * size:.0f} "
            f"objects/s, from another process): {len(latencies)} batches, {dropped} scans "
            f"superseded or dropped; "
            f"put-to-tracker p50 {np.percentile(latencies, 50):.2f} ms, "
            f"p99 {np.percentile(latencies, 99):.2f} ms"
        )


if __name__ == "__main__":
    if sys.argv[1:2] == ["--flood"]:
        flood(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5]))
    elif sys.argv[1:2] == ["--step"]:
        step_time()
    else:
        main()
