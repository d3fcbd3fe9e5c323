"""The suite's picture: each flight's length over optimal and its least clearance, coloured by
outcome. Its own module, so the suite's worker processes, which fly and never draw, do not
import matplotlib (half a second each at start-up)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless

import matplotlib.pyplot as plt

from sim.suite import TARGET_RATIO
from sim.summary import Summary


def plot_suite(results: list[Summary], path: Path, title: str) -> None:
    """Length over optimal and minimum clearance per scenario, coloured by outcome."""
    names = [s.scenario for s in results]
    colour = [
        "#2ca02c" if s.reached and not s.collisions else "#d62728" if s.reachable else "#999999"
        for s in results
    ]
    x = range(len(results))
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(max(8.0, 0.28 * len(results)), 7.5), sharex=True
    )
    top.bar(x, [s.length_ratio or 0.0 for s in results], color=colour)
    top.axhline(1.0, color="black", linewidth=0.8)
    top.axhline(TARGET_RATIO, color="#d62728", linestyle="--", label=f"target mean {TARGET_RATIO}")
    top.set_ylabel("path length / optimal")
    top.set_title(title)
    top.legend(loc="upper right", fontsize=8)
    bottom.bar(x, [s.min_clearance_m or 0.0 for s in results], color=colour)
    radii = [s.radius_m for s in results]
    bottom.scatter(x, radii, marker="_", s=150, c="black", label="vehicle radius (contact)")
    bottom.set_ylabel("min clearance [m]")
    bottom.legend(loc="upper right", fontsize=8)
    bottom.set_xticks(list(x), names, rotation=90, fontsize=7)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
