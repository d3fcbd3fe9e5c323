"""What a ROS 2 message costs ingest: decode (rosbags' CDR) and conversion to local NED.

A 720-ray LaserScan (the rate of a 20 Hz 2D lidar) and a 10 000-point PointCloud2 (a 3D lidar
at 10 Hz, half its points in the height band), judged by ``Ingest.accept`` as the daemon does
(every check included), 300 messages each, 3 runs, long-lived objects frozen out of the
garbage collector first as the daemon does; median and p99 per message, and the share
of one core at the sensor's rate. Run: ``python benchmarks/ros_ingest.py``.
"""

from __future__ import annotations

import gc
import math
import statistics
import time

import numpy as np

from companion.core.ingest import Ingest, IngestConfig
from companion.core.ros import LASER_SCAN, POINT_CLOUD, RosSection
from companion.core.wire import ObstacleReport
from sim.ros_messages import attachment, laser_scan, point_cloud, rmw_zenoh_key

MESSAGES = 300
RUNS = 3
ROS = RosSection.model_validate(
    {
        "sensors": [
            {"name": "scan", "topic": "/scan", "type": LASER_SCAN, "frame_id": "laser"},
            {"name": "cloud", "topic": "/points", "type": POINT_CLOUD, "frame_id": "lidar"},
        ]
    }
)


def timed(kind: str) -> list[float]:
    rng = np.random.default_rng(0)
    now = 1000.0
    ingest = Ingest(IngestConfig(max_age_s=10.0), lambda t: (0.0, 0.0, 0.3), ROS)
    if kind == "scan":
        key = rmw_zenoh_key("/scan", LASER_SCAN)
        payloads = [laser_scan(rng.uniform(0.5, 25.0, 720), now) for _ in range(10)]
    else:
        key = rmw_zenoh_key("/points", POINT_CLOUD)
        angles = rng.uniform(0, 2 * math.pi, 10_000)
        r = rng.uniform(1.0, 30.0, 10_000)
        z = np.where(rng.random(10_000) < 0.5, rng.uniform(-0.9, 0.9, 10_000), -5.0)
        xyz = np.column_stack((r * np.cos(angles), r * np.sin(angles), z))
        payloads = [point_cloud(xyz, now)]
    ingest.accept(kind, payloads[0], now, key, attachment(0, now))  # rosbags builds its decoder
    gc.freeze()  # as the daemon does once it is up (companion/shell/daemon.py)
    times = []
    for seq in range(MESSAGES):
        payload = payloads[seq % len(payloads)]
        began = time.perf_counter()
        verdict = ingest.accept(kind, payload, now, key, attachment(seq + 1, now))
        times.append((time.perf_counter() - began) * 1e3)
        assert isinstance(verdict, ObstacleReport), verdict
    return times


def main() -> None:
    for kind, rate, target in (("scan", 20, 1.0), ("cloud", 10, 5.0)):
        runs = [timed(kind) for _ in range(RUNS)]
        p50 = statistics.median(statistics.median(r) for r in runs)
        p99 = statistics.median(float(np.percentile(r, 99)) for r in runs)
        what = "LaserScan, 720 rays" if kind == "scan" else "PointCloud2, 10 000 points"
        print(
            f"{what}: p50 {p50:.2f} ms, p99 {p99:.2f} ms per message (target < {target:g} ms; "
            f"p99/target {p99 / target:.2f}); at {rate} Hz {p50 * rate / 10:.1f} % of one core"
        )


if __name__ == "__main__":
    main()
