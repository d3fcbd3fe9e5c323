"""``companion bench``: the comparative study and the growth experiment, measured."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from companion.cli import COMMANDS
from companion.cli.progress import ProgressBar
from companion.errors import InputError
from companion.study.config import GeneticConfig, StudyConfig
from companion.study.movingai import benchmark_folder
from companion.study.planners import PLANNERS
from companion.study.references import available
from companion.study.sweep import Sweep
from companion.tomlfile import load_toml

QUICK_MAX_CELLS = 4096


def add_parsers(commands: Any) -> None:
    p = commands.add_parser(
        "bench",
        help=COMMANDS["bench"].help,
        description="Run every planner on random and Moving AI maps; write CSV, JSON and plots.",
    )
    p.add_argument("--quick", action="store_true", help="small grids and a lighter GA (< 30 s)")
    p.add_argument("--out", type=Path, default=Path("bench-out"), help="output folder")
    p.add_argument("--sizes", type=_ints, help="grid sides, e.g. 16,32,64 (default 16..512)")
    p.add_argument("--densities", type=_floats, help="obstacle densities, e.g. 0.1,0.25")
    p.add_argument("--seeds", type=int, help="random maps per size and density (default 3)")
    p.add_argument(
        "--movingai", type=Path, help="Moving AI folder (default: the maps the package ships)"
    )
    p.add_argument("--planners", type=_names, help="planners to run, e.g. apf,astar")
    p.add_argument("--no-reference", action="store_true", help="leave out pyastar2d/networkx")
    p.add_argument("--config", type=Path, help="planner TOML; see configs/planner.toml")
    p.set_defaults(run=run_bench)


def _ints(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: write whole numbers like 16,32,64") from None
    if any(v < 2 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: a grid side is at least 2")
    return values


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: write numbers like 0.1,0.25") from None
    if any(not 0.0 <= v < 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: a density is in [0, 1)")
    return values


def _names(text: str) -> list[str]:
    names = text.split(",")
    unknown = [n for n in names if n not in PLANNERS]
    if unknown:
        raise argparse.ArgumentTypeError(
            f"unknown planner {', '.join(unknown)}; choose from {', '.join(PLANNERS)}"
        )
    return names


def sweep_for(args: argparse.Namespace) -> Sweep:
    config = load_toml(StudyConfig, args.config) if args.config else StudyConfig()
    movingai = args.movingai or benchmark_folder()
    if not movingai.is_dir():
        raise InputError(f"Moving AI folder {movingai}: no such folder")
    base = Sweep(movingai=movingai, config=config)
    if args.quick:
        light_ga = GeneticConfig(population=20, generations=30)
        base = Sweep(
            sizes=(16, 32, 64),
            densities=(0.2,),
            seeds=2,
            movingai=movingai,
            movingai_rows=1,
            movingai_max_cells=QUICK_MAX_CELLS,
            budget_s=0.5,
            config=config.model_copy(update={"ga": light_ga}),
        )
    return Sweep(
        sizes=args.sizes or base.sizes,
        densities=args.densities or base.densities,
        seeds=args.seeds or base.seeds,
        movingai=base.movingai,
        movingai_rows=base.movingai_rows,
        movingai_max_cells=base.movingai_max_cells,
        repeats=base.repeats,
        budget_s=base.budget_s,
        planners=args.planners or base.planners,
        config=base.config,
    )


def run_bench(args: argparse.Namespace) -> int:
    from companion.study.report import table, write
    from companion.study.sweep import run  # the study and its plots load only for this command

    sweep = sweep_for(args)
    references = {} if args.no_reference else available()
    progress = ProgressBar() if not os.environ.get("COMPANION_NO_PROGRESS") else None
    study = run(sweep, references, progress)
    print(table(study))
    for path in write(study, args.out):
        print(f"wrote {path}")
    return 0
