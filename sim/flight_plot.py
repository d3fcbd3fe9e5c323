"""The picture of a flight: the world from above with the flown path coloured by speed, the tracks
as the companion saw them, its virtual obstacles and the goal; beside it speed and clearance
over time. Drawn from the flight log alone, so a saved log can be plotted again later."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.patches import Circle, Rectangle
from matplotlib.patches import Polygon as PolygonPatch

from companion.shell.flight_log import FlightLog
from sim.scenario import build_world
from sim.summary import Summary, scenario_of
from sim.world import Box, Cylinder, World

OBSTACLE = "#3a3a3a"
TRACK_SAMPLES = 60
"""Tick records whose tracks are drawn (evenly spread): the picture, not every tick."""


def draw_world(ax: Axes, world: World) -> None:
    """Obstacles as they stood at the start; a moving one also where it went (dashed)."""
    if world.cells is not None:
        h, w = world.cells.blocked.shape
        r = world.cells.resolution
        shown = np.ma.masked_array(np.ones((h, w)), mask=~world.cells.blocked)
        ax.imshow(
            shown,
            cmap=ListedColormap([OBSTACLE]),
            origin="lower",
            extent=(0, w * r, 0, h * r),
            interpolation="nearest",
        )
    for shape in world.shapes:
        if isinstance(shape, Box):
            (n, e), (sn, se) = shape.center, shape.size
            ax.add_patch(Rectangle((e - se / 2, n - sn / 2), se, sn, color=OBSTACLE))
        elif isinstance(shape, Cylinder):
            n, e = shape.center
            ax.add_patch(Circle((e, n), shape.radius, color=OBSTACLE))
            if shape.velocity != (0.0, 0.0):
                ax.annotate(
                    "",
                    xy=(e + shape.velocity[1] * 5, n + shape.velocity[0] * 5),
                    xytext=(e, n),
                    arrowprops={"arrowstyle": "->", "color": OBSTACLE, "linestyle": "--"},
                )
        else:
            ax.add_patch(PolygonPatch(shape.vertices[:, ::-1], closed=True, color=OBSTACLE))


def plot_flight(log: FlightLog, summary: Summary, out: Path) -> None:
    """Write the PNG of the flight in ``log`` to ``out``."""
    scenario = scenario_of(log)
    world = build_world(scenario, Path("/"))  # the header's map path is absolute
    fig = plt.figure(figsize=(13.0, 7.0))
    grid = fig.add_gridspec(2, 2, width_ratios=(1.6, 1.0), hspace=0.3, wspace=0.25)
    ax = fig.add_subplot(grid[:, 0])
    draw_world(ax, world)
    truth = log.truth
    t = np.array([r.t for r in truth])
    ne = np.array([r.position[:2] for r in truth]).reshape(-1, 2)
    speed = np.array([r.speed_mps for r in truth])
    if len(ne) > 1:
        segments = np.stack((ne[:-1, ::-1], ne[1:, ::-1]), axis=1)
        lines = LineCollection(segments.tolist(), cmap="plasma", linewidths=2.4)
        lines.set_array(speed[1:])
        ax.add_collection(lines)
        fig.colorbar(lines, ax=ax, shrink=0.7, pad=0.02, label="speed [m/s]")
    seen = log.ticks[:: max(1, len(log.ticks) // TRACK_SAMPLES)]
    tracks = np.array([k[:2] for r in seen for k in r.tracks]).reshape(-1, 2)
    if len(tracks):
        ax.scatter(tracks[:, 1], tracks[:, 0], s=6, c="#1f77b4", alpha=0.25, label="tracks as seen")
    virtual = np.array([v for r in log.ticks for v in r.virtual]).reshape(-1, 2)
    if len(virtual):
        ax.scatter(
            virtual[:, 1],
            virtual[:, 0],
            marker="s",
            s=8,
            c="#ff4fa3",
            alpha=0.6,
            label=f"virtual obstacles ({len(virtual)})",
        )
    (sn, se), (gn, ge) = scenario.vehicle.start, scenario.goal.position
    ax.scatter(
        [se], [sn], marker="o", s=90, c="#2ca02c", edgecolors="white", zorder=5, label="start"
    )
    ax.scatter(
        [ge], [gn], marker="*", s=260, c="#d62728", edgecolors="white", zorder=5, label="goal"
    )
    centres = [shape.center_at(0.0) for shape in world.shapes]
    points = np.vstack([ne, [[sn, se], [gn, ge]], np.reshape(centres, (-1, 2))])
    low, high = points.min(axis=0) - 3.0, points.max(axis=0) + 3.0
    if world.cells is not None:
        h, w = world.cells.blocked.shape
        low = np.minimum(low, 0.0)
        high = np.maximum(high, (h * world.cells.resolution, w * world.cells.resolution))
    ax.set_xlim(low[1], high[1])
    ax.set_ylim(low[0], high[0])
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4, fontsize=8)
    outcome = "reached the goal" if summary.reached else "did NOT reach the goal"
    ratio = f", {summary.length_ratio:.2f} x optimal" if summary.length_ratio else ""
    ax.set_title(
        f"{summary.scenario} ({summary.mode}): {outcome} in {summary.time_s:.1f} s\n"
        f"path {summary.path_length_m:.1f} m{ratio}; collisions {summary.collisions}; "
        f"escapes {summary.virtual_obstacles}"
    )
    top = fig.add_subplot(grid[0, 1])
    top.plot(t, speed, color="#7b3294")
    top.set_ylabel("speed [m/s]")
    top.set_title("over time")
    bottom = fig.add_subplot(grid[1, 1], sharex=top)
    clearance = np.array([r.clearance_m for r in truth], dtype=np.float64)  # none: NaN, a gap
    bottom.plot(t, np.minimum(clearance, 10.0), color="#008837", label="clearance (cut at 10 m)")
    bottom.axhline(scenario.vehicle.radius_m, color="#d62728", linestyle="--", label="contact")
    bottom.set_ylim(bottom=0.0)
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("clearance [m]")
    bottom.legend(loc="upper right", fontsize=8)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)
