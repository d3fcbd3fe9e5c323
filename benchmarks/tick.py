"""The daemon's control tick under load: 50 tracks and 200 points per second, 160 x 160 window.

Runs the pure pipeline (grid update, navigator, governor) at 20 Hz of simulated time with the
vehicle moving through the field of tracks; prints the median and p99 tick time over 400 ticks,
median of 3 runs, and the share of one core a 20 Hz loop would take. Long-lived objects are
frozen out of the garbage collector first, as the daemon does after start-up. Run:
``python benchmarks/tick.py [--profile]``.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import pstats
import statistics
import time

import numpy as np

from companion.core.governor import GovernorConfig
from companion.core.navigator import NavigatorConfig
from companion.core.pipeline import Pipeline, StalenessConfig
from companion.core.rolling_grid import GridConfig
from companion.core.types import Evidence, TrackEstimate, Tracks, VehicleState

RATE_HZ = 20.0
TICKS = 400


def tracks_around(rng: np.random.Generator, centre: np.ndarray, t: float) -> list[TrackEstimate]:
    out = []
    for i in range(50):
        angle, r = rng.uniform(0, 2 * np.pi), rng.uniform(4.0, 18.0)
        moving = i % 5 == 0
        velocity = (float(rng.normal(0, 1)), float(rng.normal(0, 1))) if moving else (0.0, 0.0)
        cov = np.diag([0.01, 0.01, 0.1, 0.1])
        out.append(
            TrackEstimate(
                i,
                (float(centre[0] + r * np.cos(angle)), float(centre[1] + r * np.sin(angle))),
                velocity,
                cov,
                (0.8, 0.8),
                "circle",
                True,
                5.0,
                20,
                ("s",),
                t,
            )
        )
    return out


def run(seed: int) -> list[float]:
    rng = np.random.default_rng(seed)
    pipeline = Pipeline.build(
        GridConfig(), NavigatorConfig(), GovernorConfig(), StalenessConfig(), 0.4, 5.0, RATE_HZ
    )
    position = np.array([0.0, 0.0, -5.0])
    tracks = Tracks.of(tracks_around(rng, position, 0.0), 0.0)
    times = []
    walls = np.vstack(
        [  # two walls along the way, re-observed as a range sensor would
            np.column_stack((np.linspace(-10, 60, 700), np.full(700, y))) for y in (-9.0, 9.0)
        ]
    )
    for k in range(TICKS):
        t = k / RATE_HZ
        points = walls[rng.integers(0, len(walls), 10)]  # 200 points/s at 20 Hz
        evidence = [Evidence("lidar", t, tuple(map(tuple, points.tolist())))]
        state = VehicleState(position.copy(), np.array([1.5, 0.0, 0.0]), 0.0)
        began = time.perf_counter()
        result = pipeline.tick(state, tracks, evidence, (200.0, 0.0), 0.05, t)
        times.append((time.perf_counter() - began) * 1e3)
        position[:2] += result.setpoint.velocity[:2] / RATE_HZ
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    if args.profile:
        profile = cProfile.Profile()
        profile.runcall(run, 0)
        pstats.Stats(profile).sort_stats("cumtime").print_stats(25)
        return
    gc.freeze()  # as the daemon does once it is up (companion/shell/daemon.py)
    runs = [run(seed) for seed in range(3)]
    p50 = statistics.median(statistics.median(r) for r in runs)
    p99 = statistics.median(float(np.percentile(r, 99)) for r in runs)
    print(
        f"tick, 50 tracks, 200 points/s, 160 x 160 window: p50 {p50:.2f} ms, p99 {p99:.2f} ms "
        f"(median of 3 runs of {TICKS}); at {RATE_HZ:.0f} Hz that is {p50 * RATE_HZ / 10:.1f} % "
        "of one core for the tick alone"
    )


if __name__ == "__main__":
    main()
