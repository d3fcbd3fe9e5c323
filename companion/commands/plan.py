"""``companion plan``: plan once on a Moving AI map or on the paper's worked example."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from companion import paper_example
from companion.config import PlannerConfig, load_toml
from companion.grid import Cell, Grid
from companion.movingai import parse_map
from companion.planners import PLANNERS
from companion.planners.interface import PlanResult
from companion.plotting import plot_plan


def add_parser(commands: Any) -> None:
    p = commands.add_parser(
        "plan",
        help="plan a path on a grid map",
        description="Plan from start to goal on a Moving AI .map file or on the paper's example.",
    )
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("map", nargs="?", type=Path, help="a Moving AI .map file")
    where.add_argument("--example", choices=["paper"], help="the seed paper's worked example")
    p.add_argument("--start", type=parse_cell, help="start cell X,Y (column, row)")
    p.add_argument("--goal", type=parse_cell, help="goal cell X,Y (column, row)")
    p.add_argument("--planner", choices=sorted(PLANNERS), default="apf")
    p.add_argument("--config", type=Path, help="planner TOML ([field], [descent]); see configs/")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", type=Path, metavar="FILE.png", help="write a picture of the plan")
    p.set_defaults(run=run)


def parse_cell(text: str) -> Cell:
    """``"X,Y"`` as two whole numbers."""
    parts = text.split(",")
    if len(parts) != 2 or not all(part.strip().lstrip("-").isdigit() for part in parts):
        raise argparse.ArgumentTypeError(f"{text!r} is not a cell: write X,Y as two whole numbers")
    return (int(parts[0]), int(parts[1]))


def run(args: argparse.Namespace) -> int:
    config = load_toml(PlannerConfig, args.config) if args.config else PlannerConfig()
    if args.example:
        grid, title = paper_example.grid(), "the paper's worked example (4 x 5)"
        start, goal = args.start or paper_example.START, args.goal or paper_example.GOAL
    else:
        if args.start is None or args.goal is None:
            raise ValueError("--start X,Y and --goal X,Y are needed with a map")
        grid, title = parse_map(args.map), f"{args.map.name} ({{w}} x {{h}})"
        start, goal = args.start, args.goal
        title = title.format(w=grid.width, h=grid.height)

    began = time.perf_counter()
    result = PLANNERS[args.planner](grid, start, goal, config)
    elapsed_ms = (time.perf_counter() - began) * 1e3

    if args.plot:
        plot_plan(grid, result, start, goal, args.plot, title, "lower" if args.example else "upper")
    if args.json:
        print(json.dumps(summary(result, elapsed_ms)))
    else:
        print(describe(result, grid, title, elapsed_ms))
        if args.example:
            print("note: the paper's P_g column is reproduced exactly; its g and Pi tables depart")
            print("      from its own formulas and are not (docs/paper-example.md says how).")
        if args.plot:
            print(f"picture: {args.plot.resolve()}")
    sys.stdout.flush()
    return 0


def summary(result: PlanResult, elapsed_ms: float) -> dict[str, Any]:
    """The ``--json`` object; the same fields for every planner."""
    return {
        "planner": result.planner,
        "reached": result.reached,
        "length": result.length,
        "steps": result.steps,
        "path": [list(cell) for cell in result.path],
        "virtual_obstacles": len(result.virtual_obstacles),
        "time_ms": elapsed_ms,
        "reason": result.reason,
        "detail": result.detail,
        "stats": dict(result.stats),
    }


def describe(result: PlanResult, grid: Grid, title: str, elapsed_ms: float) -> str:
    outcome = "reached the goal" if result.reached else f"did not reach the goal ({result.detail})"
    return (
        f"{result.planner} on {title}: {outcome} in {result.steps} steps, "
        f"length {result.length:.2f} cells, {len(result.virtual_obstacles)} virtual obstacles, "
        f"{elapsed_ms:.1f} ms"
    )
