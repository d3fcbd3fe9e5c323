"""Fleets in lockstep: the shipped fleet scenarios over seeds, and how the traffic each vehicle
receives grows with the fleet at a constant density.

``python benchmarks/fleet.py seeds --seeds 5 [--first 0] [--scenario swap-8 ...] [--alone]``:
every shipped fleet (or those named) flown with each timing seed from ``--first``; a line per
flight and a table per scenario (flights with every goal reached, inter-vehicle contacts,
obstacle collisions, the closest pair beyond the sum of radii, the longest stall). ``--alone``:
the vehicles share nothing (each companion as it was before fleets), the baseline.

``python benchmarks/fleet.py scale --vehicles 10 25 50``: ``sim.fleet_scenarios.over_forest``
fleets (400 m^2 and 3.3 trees per vehicle, each flying 30-50 m); per vehicle, fleet messages
and bytes received per second, each core's share of a CPU, the others in its 3 x 3 key cells
(those it hears: fewer near the forest's edge) and the messages per such neighbour; the growth
exponent of each against the fleet's size (a log-log fit: 0 is constant per vehicle, the goal).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sim import fleet
from sim.fleet_scenarios import over_forest
from sim.scenario import FLEETS, FleetScenario, load_any


def flown(scenario: FleetScenario, seed: int, cooperative: bool = True) -> fleet.FleetSummary:
    began = time.perf_counter()
    result = fleet.fly(scenario, FLEETS, "realistic", seed, cooperative=cooperative)
    s = fleet.summarize_fleet(result, "realistic")
    print(
        f"{s.scenario} seed {seed}: {s.reached}/{s.vehicles} reached, contacts {s.contacts}, "
        f"collisions {s.collisions}, closest {s.closest_m:+.2f} m, longest stall "
        f"{s.longest_stall_s:.1f} s, {s.time_s:.1f} s of flight in "
        f"{time.perf_counter() - began:.0f} s",
        flush=True,
    )
    return s


def seeds(names: list[str], count: int, first: int, cooperative: bool) -> None:
    rows = []
    for name in names:
        scenario, _ = load_any(FLEETS / f"{name}.toml")
        assert isinstance(scenario, FleetScenario)
        runs = [flown(scenario, seed, cooperative) for seed in range(first, first + count)]
        rows.append(
            f"| {name} | {len(scenario.vehicles)} | {count} | "
            f"{sum(r.reached == r.vehicles for r in runs)} | {sum(r.contacts for r in runs)} | "
            f"{sum(r.collisions for r in runs)} | {min(r.closest_m for r in runs):+.2f} | "
            f"{max(r.longest_stall_s for r in runs):.1f} |"
        )
    print(
        "\n| fleet | vehicles | seeds | all reached | contacts | collisions | closest [m] "
        "| longest stall [s] |\n| --- | --- | --- | --- | --- | --- | --- | --- |"
    )
    print("\n".join(rows))


def scale(sizes: list[int], seed: int) -> None:
    rows = []
    for n in sizes:
        s = flown(over_forest(n, seed), 0)
        per_neighbour = s.received_per_vehicle_hz / max(s.neighbours_per_vehicle, 1e-9)
        rows.append(
            (
                n,
                s.received_per_vehicle_hz,
                s.received_bytes_per_vehicle_hz,
                s.cpu_per_vehicle,
                s.neighbours_per_vehicle,
                per_neighbour,
            )
        )
    print(
        "\n| vehicles | messages/s per vehicle | kB/s per vehicle | CPU per vehicle "
        "| neighbours in its cells | messages/s per neighbour |\n"
        "| --- | --- | --- | --- | --- | --- |"
    )
    for n, msgs, size, cpu, near, per in rows:
        print(
            f"| {n} | {msgs:.1f} | {size / 1e3:.1f} | {100 * cpu:.1f} % | {near:.1f} | {per:.1f} |"
        )
    if len(rows) > 1:
        logs = np.log(np.array(rows))
        for k, what in (
            (1, "messages per vehicle"),
            (2, "bytes per vehicle"),
            (3, "CPU per vehicle"),
            (4, "neighbours per vehicle"),
            (5, "messages per neighbour"),
        ):
            slope = np.polyfit(logs[:, 0], logs[:, k], 1)[0]
            print(f"{what} grow as N^{slope:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    by_seed = commands.add_parser("seeds")
    by_seed.add_argument("--seeds", type=int, default=5)
    by_seed.add_argument(
        "--first", type=int, default=0, help="the first seed (to share the seeds among processes)"
    )
    by_seed.add_argument(
        "--alone", action="store_true", help="the vehicles share nothing: the baseline"
    )
    by_seed.add_argument(
        "--scenario", action="append", choices=sorted(p.stem for p in FLEETS.glob("*.toml"))
    )
    by_size = commands.add_parser("scale")
    by_size.add_argument("--vehicles", type=int, nargs="+", default=[10, 25, 50])
    by_size.add_argument("--seed", type=int, default=1)
    options = parser.parse_args()
    if options.command == "seeds":
        names = options.scenario or sorted(p.stem for p in FLEETS.glob("*.toml"))
        seeds(names, options.seeds, options.first, not options.alone)
    else:
        scale(options.vehicles, options.seed)


if __name__ == "__main__":
    main()
