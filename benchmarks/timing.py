"""What real time does to the core on this machine: the figures behind lockstep's ``realistic``.

Flies a shipped scenario in real time (the daemon through the real MAVSDK and Zenoh on loopback,
the simulator on its own thread, as ``companion sim`` does) and watches every step of the core:
the control tick's intervals (jitter, overruns), each obstacle report's transport time (arrival
on the daemon's clock minus its stamp minus the sensor's own latency), lost reports (sequence
gaps) and reports that arrived after a newer one. Prints medians and tails over ``--runs``.

    .venv/bin/python benchmarks/timing.py --runs 3
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
from typing import Any

import numpy as np

from companion.core.companion import TickInputs, TickOutputs
from sim import realtime
from sim.scenario import load, resolve


async def watch(name: str, instance: int) -> dict[str, list[float]]:
    scenario, world = load(resolve(name))
    ticks: list[float] = []
    transport: list[float] = []
    seqs: list[int] = []
    async with realtime.flying(scenario, world, instance) as f:
        core = f.daemon.core
        step = core.step

        def observed(inputs: TickInputs, now: float) -> TickOutputs:
            ticks.append(now)
            for arrival in inputs.reports:
                report = json.loads(arrival.payload)
                transport.append(arrival.at_s - report["stamp_s"] - scenario.sensor.latency_s)
                seqs.append(report["seq"])
            return step(inputs, now)

        core.step = observed  # type: ignore[method-assign]
        await asyncio.sleep(25.0)  # a stretch of flight; nothing to wait for but time itself
    gaps = np.diff(seqs)
    return {
        "interval": list(np.diff(ticks)),
        "transport": transport,
        "lost": [float(np.sum(gaps[gaps > 1] - 1)) / max(1, len(seqs))],
        "late": [float(np.sum(gaps < 1)) / max(1, len(seqs))],
    }


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--scenario", default="u-trap")
    parser.add_argument("--instance", type=int, default=38)
    args = parser.parse_args()
    period = 0.05
    rows: dict[str, list[Any]] = {k: [] for k in ("jitter", "overrun", "p50", "p99", "lost")}
    for run in range(args.runs):
        seen = asyncio.run(watch(args.scenario, args.instance))
        interval = seen["interval"]
        late = [i for i in interval if i > 1.5 * period]
        rows["jitter"].append(statistics.pstdev([i for i in interval if i <= 1.5 * period]))
        rows["overrun"].append(len(late) / max(1, len(interval)))
        rows["p50"].append(pct(seen["transport"], 50))
        rows["p99"].append(pct(seen["transport"], 99))
        rows["lost"].append(seen["lost"][0])
        print(
            f"run {run + 1}: {len(interval)} ticks, interval sd {rows['jitter'][-1] * 1e3:.2f} ms, "
            f"overruns {rows['overrun'][-1]:.2%} (longest {max(interval) * 1e3:.0f} ms); "
            f"report transport p50 {rows['p50'][-1] * 1e3:.2f} ms, "
            f"p99 {rows['p99'][-1] * 1e3:.2f} ms; lost {rows['lost'][-1]:.2%}, "
            f"out of order {seen['late'][0]:.2%}",
            flush=True,
        )
    print(
        f"median of {args.runs}: tick jitter sd {statistics.median(rows['jitter']) * 1e3:.2f} ms, "
        f"overruns {statistics.median(rows['overrun']):.2%} of ticks, "
        f"report transport p50 {statistics.median(rows['p50']) * 1e3:.2f} ms "
        f"p99 {statistics.median(rows['p99']) * 1e3:.2f} ms, "
        f"lost {statistics.median(rows['lost']):.2%}"
    )


if __name__ == "__main__":
    main()
