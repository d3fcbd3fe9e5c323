"""The picture of a fleet's flight: every vehicle's path over the world, its start and goal,
the contacts if any; beside it the closest pair's separation over time."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from sim.fleet import FleetFlight, FleetSummary
from sim.flight_plot import draw_world
from sim.scenario import build_world


def plot_fleet(flown: FleetFlight, summary: FleetSummary, base: Path, out: Path) -> None:
    """Write the PNG of ``flown`` to ``out`` (``base``: the folder its map path is relative to)."""
    world = build_world(flown.scenario, base)
    fig, (ax, over) = plt.subplots(
        1, 2, figsize=(14.0, 7.0), gridspec_kw={"width_ratios": (1.5, 1.0), "wspace": 0.25}
    )
    draw_world(ax, world)
    colours = plt.get_cmap("tab20")(np.linspace(0, 1, max(len(flown.logs), 2)))
    ends: list[np.ndarray[tuple[int, int], np.dtype[np.float64]]] = []
    for colour, log, member in zip(colours, flown.logs, flown.scenario.vehicles, strict=True):
        ne = np.array([r.position[:2] for r in log.truth]).reshape(-1, 2)
        ax.plot(ne[:, 1], ne[:, 0], color=colour, linewidth=1.6)
        (sn, se), (gn, ge) = member.start, member.goal
        ax.scatter([se], [sn], marker="o", s=40, color=colour, edgecolors="white", zorder=5)
        ax.scatter([ge], [gn], marker="*", s=120, color=colour, edgecolors="white", zorder=5)
        ends += [ne, np.array([[sn, se], [gn, ge]])]
    where = {m.id: k for k, m in enumerate(flown.scenario.vehicles)}
    for t, a, b in flown.separations.contacts:
        for name in (a, b):
            truth = flown.logs[where[name]].truth
            near = min(truth, key=lambda r: abs(r.t - t)) if truth else None
            if near is not None:
                ax.scatter([near.position[1]], [near.position[0]], marker="x", s=80, c="red")
    points = np.vstack(ends)
    low, high = points.min(axis=0) - 3.0, points.max(axis=0) + 3.0
    ax.set_xlim(low[1], high[1])
    ax.set_ylim(low[0], high[0])
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title(
        f"{summary.scenario} (lockstep, {summary.timing}): {summary.reached}/{summary.vehicles} "
        f"reached in {summary.time_s:.1f} s\ncontacts {summary.contacts} (red x), obstacle "
        f"collisions {summary.collisions}; o start, * goal"
    )
    series = np.array(flown.separations.over_time).reshape(-1, 2)
    over.plot(series[:, 0], np.minimum(series[:, 1], 10.0), color="#2c7bb6")
    over.axhline(0.0, color="#d62728", linestyle="--", label="contact (sum of radii)")
    over.set_xlabel("time [s]")
    over.set_ylabel("closest pair beyond the sum of radii [m] (cut at 10 m)")
    over.set_title(f"separation: closest {summary.closest_m:+.2f} m")
    over.legend(loc="upper right", fontsize=8)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)
