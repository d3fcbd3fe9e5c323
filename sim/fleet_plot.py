"""The picture of a fleet's flight, lockstep or real time: every vehicle's path over the world,
its start and goal, the contacts if any; beside it the closest pair's separation over time."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt

from sim.fleet import FleetFlight, FleetSummary, Separations
from sim.flight_plot import draw_world
from sim.scenario import FleetScenario, build_world

Track = npt.NDArray[np.float64]
"""A vehicle's true path: rows ``(t, north, east)``."""


def plot_fleet(flown: FleetFlight, summary: FleetSummary, base: Path, out: Path) -> None:
    """Write the PNG of a lockstep flight to ``out`` (``base``: the folder its map path is
    relative to)."""
    tracks = [
        np.array([(r.t, r.position[0], r.position[1]) for r in log.truth]).reshape(-1, 3)
        for log in flown.logs
    ]
    title = (
        f"{summary.scenario} (lockstep, {summary.timing}): {summary.reached}/{summary.vehicles} "
        f"reached in {summary.time_s:.1f} s\ncontacts {summary.contacts} (red x), obstacle "
        f"collisions {summary.collisions}; o start, * goal"
    )
    draw_fleet(flown.scenario, tracks, flown.separations, title, base, out)


def draw_fleet(
    fleet: FleetScenario,
    tracks: list[Track],
    separations: Separations,
    title: str,
    base: Path,
    out: Path,
) -> None:
    """Every vehicle's path over the world, its start and goal, the contacts; beside it the
    closest pair's separation over time (``separations.over_time``)."""
    world = build_world(fleet, base)
    fig, (ax, over) = plt.subplots(
        1, 2, figsize=(14.0, 7.0), gridspec_kw={"width_ratios": (1.5, 1.0), "wspace": 0.25}
    )
    draw_world(ax, world)
    colours = plt.get_cmap("tab20")(np.linspace(0, 1, max(len(tracks), 2)))
    ends: list[npt.NDArray[np.float64]] = []
    for colour, track, member in zip(colours, tracks, fleet.vehicles, strict=True):
        ax.plot(track[:, 2], track[:, 1], color=colour, linewidth=1.6)
        (sn, se), (gn, ge) = member.start, member.goal
        ax.scatter([se], [sn], marker="o", s=40, color=colour, edgecolors="white", zorder=5)
        ax.scatter([ge], [gn], marker="*", s=120, color=colour, edgecolors="white", zorder=5)
        ends += [track[:, 1:], np.array([[sn, se], [gn, ge]])]
    where = {m.id: k for k, m in enumerate(fleet.vehicles)}
    for t, a, b in separations.contacts:
        for name in (a, b):
            track = tracks[where[name]]
            if len(track):
                _, n, e = track[int(np.argmin(np.abs(track[:, 0] - t)))]
                ax.scatter([e], [n], marker="x", s=80, c="red")
    points = np.vstack(ends)
    low, high = points.min(axis=0) - 3.0, points.max(axis=0) + 3.0
    ax.set_xlim(low[1], high[1])
    ax.set_ylim(low[0], high[0])
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title(title)
    series = np.array(separations.over_time).reshape(-1, 2)
    over.plot(series[:, 0], np.minimum(series[:, 1], 10.0), color="#2c7bb6")
    over.axhline(0.0, color="#d62728", linestyle="--", label="contact (sum of radii)")
    over.set_xlabel("time [s]")
    over.set_ylabel("closest pair beyond the sum of radii [m] (cut at 10 m)")
    over.set_title(f"separation: closest {separations.closest_m:+.2f} m")
    over.legend(loc="upper right", fontsize=8)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)
