"""PNG pictures of a plan: the potential as a heat map, obstacles, virtual obstacles, the path."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import matplotlib

matplotlib.use("Agg")  # headless: no display on a companion computer or in CI

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap

from companion.core.grid import Cell, Grid
from companion.core.planning import PlanResult


def plot_plan(
    grid: Grid,
    result: PlanResult,
    start: Cell,
    goal: Cell,
    out: Path,
    title: str,
    origin: Literal["upper", "lower"] = "upper",
) -> None:
    """Write a PNG a person reads at a glance. ``origin="lower"`` puts row 0 at the bottom."""
    fig, ax = plt.subplots(figsize=(9.0, 7.0))
    extent = (-0.5, grid.width - 0.5, grid.height - 0.5, -0.5)
    if origin == "lower":
        extent = (-0.5, grid.width - 0.5, -0.5, grid.height - 0.5)
    if result.field is not None:
        shown = np.ma.masked_array(result.field.total, mask=grid.blocked)
        image = ax.imshow(shown, cmap="viridis", origin=origin, extent=extent)
        fig.colorbar(image, ax=ax, shrink=0.8, label="potential P = max p_i + P_g")
    walls = np.ma.masked_array(np.ones(grid.blocked.shape), mask=~grid.blocked)
    ax.imshow(walls, cmap=ListedColormap(["#222222"]), origin=origin, extent=extent)
    if result.virtual_obstacles:
        vx, vy = np.array(result.virtual_obstacles).T
        ax.scatter(
            vx,
            vy,
            marker="s",
            s=_cell_marker(grid),
            c="#ff4fa3",
            alpha=0.55,
            linewidths=0,
            label=f"virtual obstacles ({len(vx)})",
        )
    px, py = np.array(result.path).T
    ax.plot(px, py, color="white", linewidth=2.2)
    ax.plot(px, py, color="#ff7f0e", linewidth=1.2, label=f"path ({result.length:.1f} cells)")
    ax.scatter(*start, marker="o", s=90, c="#2ca02c", edgecolors="white", zorder=5, label="start")
    ax.scatter(*goal, marker="*", s=200, c="#d62728", edgecolors="white", zorder=5, label="goal")
    status = "reached" if result.reached else f"not reached: {result.reason}"
    ax.set_title(f"{title}\n{result.planner}: {status}")
    ax.set_xlabel("x (column)")
    ax.set_ylabel("y (row)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.25, 1.0), fontsize=8)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _cell_marker(grid: Grid) -> float:
    """Marker area (points^2) that roughly fills one cell."""
    return max(4.0, (400.0 / max(grid.width, grid.height)) ** 2)
