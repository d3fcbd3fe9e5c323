"""``companion plan``: plan once on a Moving AI map or on the paper's worked example."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.cli import COMMANDS
from companion.core.grid import Cell, Grid
from companion.core.planning import PlanResult
from companion.errors import InputError
from companion.study import paper_example
from companion.study.config import StudyConfig
from companion.study.movingai import locate, parse_map, parse_scenarios
from companion.study.planners import PLANNERS
from companion.tomlfile import load_toml


def add_parsers(commands: Any) -> None:
    p = commands.add_parser(
        "plan",
        help=COMMANDS["plan"].help,
        description="Plan from start to goal on a Moving AI .map file or on the paper's example.",
    )
    p.add_argument(
        "map",
        nargs="?",
        type=lambda text: locate(text, Path()),
        help="a Moving AI .map file, or movingai:NAME.map for one the package ships",
    )
    p.add_argument("--example", choices=["paper"], help="the seed paper's worked example")
    p.add_argument("--start", type=parse_cell, help="start cell X,Y (column, row)")
    p.add_argument("--goal", type=parse_cell, help="goal cell X,Y (column, row)")
    p.add_argument("--scen", type=Path, help="a Moving AI .scen file: start and goal from --row")
    p.add_argument("--row", type=int, default=0, help="scenario row, 0 = the first (default 0)")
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


@dataclass(frozen=True)
class Problem:
    """What to plan: a grid, its endpoints, a title, and the optimal length when a file gives it."""

    grid: Grid
    start: Cell
    goal: Cell
    title: str
    optimal: float | None = None


def problem(args: argparse.Namespace) -> Problem:
    """The grid and endpoints the arguments name, checked against each other."""
    if args.example and (args.map or args.scen):
        raise InputError("--example paper takes no map and no --scen")
    if args.example:
        return Problem(
            paper_example.grid(),
            args.start or paper_example.START,
            args.goal or paper_example.GOAL,
            "the paper's worked example (4 x 5)",
        )
    if args.scen:
        return scenario_problem(args)
    if args.map is None:
        raise InputError("give a MAP file, --scen FILE, or --example paper")
    if args.start is None or args.goal is None:
        raise InputError("--start X,Y and --goal X,Y are needed with a map")
    grid = parse_map(args.map)
    return Problem(grid, args.start, args.goal, f"{args.map.name} ({grid.width} x {grid.height})")


def scenario_problem(args: argparse.Namespace) -> Problem:
    """Start, goal and optimal length from a ``.scen`` row; the map from MAP or beside the file."""
    rows = parse_scenarios(args.scen)
    if not 0 <= args.row < len(rows):
        raise InputError(f"{args.scen}: --row {args.row} is not in 0..{len(rows) - 1}")
    row = rows[args.row]
    map_path = args.map or find_map(args.scen, row.map_name)
    grid = parse_map(map_path)
    if (grid.width, grid.height) != (row.width, row.height):
        raise InputError(
            f"{args.scen}: row {args.row} is for a {row.width} x {row.height} map, "
            f"{map_path} is {grid.width} x {grid.height}"
        )
    title = f"{map_path.name} ({grid.width} x {grid.height}), {args.scen.name} row {args.row}"
    start, goal = args.start or row.start, args.goal or row.goal
    optimal = row.optimal_length if (start, goal) == (row.start, row.goal) else None
    return Problem(grid, start, goal, title, optimal)


def find_map(scen: Path, name: str) -> Path:
    """The scenario's map beside it or one folder up (``grid-scen/`` keeps its maps there)."""
    for folder in (scen.parent, scen.parent.parent):
        if (folder / name).is_file():
            return folder / name
    raise InputError(f"{scen}: its map {name} is not beside it nor one folder up; give MAP")


def run(args: argparse.Namespace) -> int:
    config = load_toml(StudyConfig, args.config) if args.config else StudyConfig()
    task = problem(args)
    grid, start, goal, title = task.grid, task.start, task.goal, task.title

    began = time.perf_counter()
    result = PLANNERS[args.planner](grid, start, goal, config)
    elapsed_ms = (time.perf_counter() - began) * 1e3

    if args.plot:
        from companion.study.plotting import (
            plot_plan,  # matplotlib only when a picture is asked for
        )

        try:
            args.plot.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(
                f"--plot {args.plot}: cannot make its folder ({exc.strerror})"
            ) from None
        plot_plan(grid, result, start, goal, args.plot, title, "lower" if args.example else "upper")
    if args.json:
        print(json.dumps(summary(result, elapsed_ms, task.optimal)))
    else:
        print(describe(result, title, elapsed_ms, task.optimal))
        if args.example:
            print("note: the paper's P_g column is reproduced exactly; its g and Pi tables depart")
            print("      from its own formulas and are not (docs/paper-example.md says how).")
        if args.plot:
            print(f"picture: {args.plot.resolve()}")
    sys.stdout.flush()
    return 0


def summary(result: PlanResult, elapsed_ms: float, optimal: float | None) -> dict[str, Any]:
    """The ``--json`` object; the same fields for every planner (``optimal`` with ``--scen``)."""
    fields: dict[str, Any] = {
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
    if optimal is not None:
        fields["optimal"] = optimal
        fields["length_ratio"] = result.length / optimal if optimal > 0 else None
    return fields


def describe(result: PlanResult, title: str, elapsed_ms: float, optimal: float | None) -> str:
    outcome = "reached the goal" if result.reached else f"did not reach the goal ({result.detail})"
    versus = f" (optimal {optimal:.2f})" if optimal is not None else ""
    return (
        f"{result.planner} on {title}: {outcome}; {result.steps} steps, "
        f"length {result.length:.2f} cells{versus}, "
        f"{len(result.virtual_obstacles)} virtual obstacles, {elapsed_ms:.1f} ms"
    )
