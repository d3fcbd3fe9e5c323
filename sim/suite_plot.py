"""The suite's picture: each flight's length over optimal and its least clearance, coloured by
outcome. Its own module, so the suite's worker processes, which fly and never draw, do not
import matplotlib (half a second each at start-up)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless

import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection

from sim.suite import TARGET_RATIO
from sim.summary import Summary


def _bars(axes: Axes, heights: list[float], colours: list[str]) -> None:
    """A bar of ``heights[i]`` at ``x = i``, as ``Axes.bar`` draws them, in one collection: a
    patch and a tick each for 207 flights were two seconds of the suite's picture."""
    boxes = [
        ((i - 0.4, 0.0), (i - 0.4, h), (i + 0.4, h), (i + 0.4, 0.0)) for i, h in enumerate(heights)
    ]
    bars = PolyCollection(boxes, facecolors=colours, edgecolors="none")
    bars.sticky_edges.y.append(0.0)  # the axis starts at 0, as a bar chart's does
    axes.add_collection(bars)
    axes.autoscale_view()


def plot_suite(results: list[Summary], path: Path, title: str) -> None:
    """Length over optimal and minimum clearance per scenario, coloured by outcome."""
    names = [s.scenario for s in results]
    colour = [
        "#2ca02c" if s.reached and not s.collisions else "#d62728" if s.reachable else "#999999"
        for s in results
    ]
    x = range(len(results))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(max(8.0, 0.28 * len(results)), 7.5))
    _bars(top, [s.length_ratio or 0.0 for s in results], colour)
    top.axhline(1.0, color="black", linewidth=0.8)
    top.axhline(TARGET_RATIO, color="#d62728", linestyle="--", label=f"target mean {TARGET_RATIO}")
    top.set_ylabel("path length / optimal")
    top.set_title(title)
    top.legend(loc="upper right", fontsize=8)
    top.set_xticks([])  # the names once, below: not shared, so the top has no ticks to lay out
    _bars(bottom, [s.min_clearance_m or 0.0 for s in results], colour)
    radii = [s.radius_m for s in results]
    bottom.scatter(x, radii, marker="_", s=150, c="black", label="vehicle radius (contact)")
    bottom.set_ylabel("min clearance [m]")
    bottom.legend(loc="upper right", fontsize=8)
    bottom.set_xticks(list(x), names, rotation=90, fontsize=7)
    top.set_xlim(bottom.get_xlim())
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
