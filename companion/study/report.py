"""What ``companion bench`` writes: a table for the terminal, CSV, JSON, and two PNG plots."""

from __future__ import annotations

import csv
import json
import statistics
from collections.abc import Iterable
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from companion.study.sweep import PAPER_CLAIM, PAPER_EXPONENT, Sample, Study


@dataclass(frozen=True)
class Row:
    """Medians over the samples of one planner on one kind and size of map."""

    planner: str
    maps: str
    samples: int
    time_ms: float
    success: float
    length_ratio: float | None
    nodes_expanded: float
    peak_kib: float | None


def _median(values: Iterable[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return statistics.median(present) if present else None


def rows(study: Study) -> list[Row]:
    """One row per planner and random-map size, then one per planner over the Moving AI maps."""
    groups: dict[tuple[str, str], list[Sample]] = {}
    for s in sorted(study.samples, key=lambda s: (s.source != "random", s.cells)):
        maps = f"random {s.side}x{s.side}" if s.source == "random" else "Moving AI"
        groups.setdefault((s.planner, maps), []).append(s)
    out = []
    for (planner, maps), group in groups.items():
        out.append(
            Row(
                planner,
                maps,
                len(group),
                statistics.median(s.time_ms for s in group),
                sum(s.reached for s in group) / len(group),
                _median(s.length_ratio for s in group),
                statistics.median(s.nodes_expanded for s in group),
                _median(s.peak_kib for s in group),
            )
        )
    return out


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def table(study: Study) -> str:
    """The terminal table: per planner and size, then growth exponents beside the paper's claim."""
    lines = [
        f"{'planner':<10} {'maps':<16} {'n':>3} {'time ms':>10} {'success':>8} "
        f"{'len/opt':>8} {'nodes':>10} {'peak KiB':>9}"
    ]
    for r in sorted(rows(study), key=lambda r: r.planner):
        lines.append(
            f"{r.planner:<10} {r.maps:<16} {r.samples:>3} {r.time_ms:>10.2f} {r.success:>8.0%} "
            f"{_fmt(r.length_ratio, '.3f'):>8} {r.nodes_expanded:>10.0f} "
            f"{_fmt(r.peak_kib, '.0f'):>9}"
        )
    lines.append("")
    lines.append("growth exponent k of time ~ cells^k on the random maps (log-log slope):")
    for planner, slope in study.exponents().items():
        lines.append(f"  {planner:<10} {slope:5.2f}")
    lines.append(f"  the paper claims for apf {PAPER_CLAIM}, i.e. k = {PAPER_EXPONENT:.0f}")
    for planner, why in study.skipped.items():
        lines.append(f"  {planner}: {why}")
    return "\n".join(lines)


def write(study: Study, out: Path) -> list[Path]:
    """Write ``bench.csv``, ``bench.json`` and the plots into ``out``; return the paths."""
    out.mkdir(parents=True, exist_ok=True)
    written = [
        out / "bench.csv",
        out / "bench.json",
        out / "time_vs_cells.png",
        out / "quality.png",
    ]
    with written[0].open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=[f.name for f in fields(Sample)])
        writer.writeheader()
        writer.writerows(asdict(s) for s in study.samples)
    report = study.to_json() | {"summary": [asdict(r) for r in rows(study)]}
    written[1].write_text(json.dumps(report, indent=1))
    plot_growth(study, written[2])
    plot_quality(study, written[3])
    return written


def plot_growth(study: Study, path: Path) -> None:
    """Median time against cells on the random maps, log-log, one line per planner."""
    fig, ax = plt.subplots(figsize=(8.5, 6.0))
    exponents = study.exponents()
    planners = list(dict.fromkeys(s.planner for s in study.samples))
    all_cells: list[int] = []
    for planner in planners:
        by_cells: dict[int, list[float]] = {}
        for s in study.samples:
            if s.planner == planner and s.source == "random":
                by_cells.setdefault(s.cells, []).append(s.time_ms)
        if not by_cells:
            continue
        cells = sorted(by_cells)
        all_cells += cells
        slope = exponents.get(planner)
        label = planner if slope is None else f"{planner} (slope {slope:.2f})"
        ax.plot(cells, [statistics.median(by_cells[c]) for c in cells], "o-", label=label)
    if all_cells:
        lo, hi = min(all_cells), max(all_cells)
        xs = np.array([lo, hi], dtype=float)
        for power, style in ((1, ":"), (2, "--")):
            ax.plot(
                xs,
                0.01 * (xs / lo) ** power,
                style,
                color="grey",
                label=f"cells^{power}" + (" (the paper's O(M^D))" if power == 2 else ""),
            )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("grid cells")
    ax.set_ylabel("median plan time [ms]")
    ax.set_title("How planning time grows with the grid (random maps)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def plot_quality(study: Study, path: Path) -> None:
    """Success rate and path length over optimal, per planner, random and Moving AI maps."""
    planners = list(dict.fromkeys(s.planner for s in study.samples))
    fig, (left, right) = plt.subplots(1, 2, figsize=(12.0, 5.0))
    width = 0.4
    for offset, source in ((-width / 2, "random"), (width / 2, "movingai")):
        rates = []
        for planner in planners:
            group = [
                s.reached for s in study.samples if s.planner == planner and s.source == source
            ]
            rates.append(100.0 * sum(group) / len(group) if group else 0.0)
        left.bar(np.arange(len(planners)) + offset, rates, width, label=source)
    left.set_xticks(range(len(planners)), planners, rotation=30)
    left.set_ylabel("goals reached [%]")
    left.set_ylim(0, 105)
    left.set_title("Success rate")
    left.legend()
    ratios = [
        [s.length_ratio for s in study.samples if s.planner == p and s.length_ratio is not None]
        for p in planners
    ]
    right.boxplot([r or [np.nan] for r in ratios], tick_labels=planners)
    right.tick_params(axis="x", labelrotation=30)
    right.axhline(1.0, color="grey", linestyle="--", linewidth=1)
    right.set_yscale("log")
    right.set_ylabel("path length / optimal (reached goals)")
    right.set_title("Optimality")
    fig.suptitle("The paper's trade-off: optimality against computation")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
