"""``companion sim``, ``companion suite`` and ``companion plot``: simulated flights, and what a
person sees of them.

Exit status: 0 when the flight (every flight, for the suite: the targets) succeeded, 1 when it
flew but failed (goal not reached, a collision), 2 for bad input, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from companion.cli import COMMANDS
from companion.errors import InputError

if TYPE_CHECKING:
    from sim.flight import Mode

DEFAULT_SCENARIO = "u-trap"
OUT = Path("sim-out")
LABELS = {"plot": "picture", "log": "flight log"}


def add_parsers(commands: Any) -> None:
    sim = commands.add_parser(
        "sim",
        help=COMMANDS["sim"].help,
        description="Fly a scenario: by default in real time, the daemon flying the simulator "
        "through the real MAVSDK and an embedded Zenoh network on loopback.",
    )
    sim.add_argument(
        "--scenario",
        default=DEFAULT_SCENARIO,
        metavar="NAME|FILE",
        help=f"a shipped scenario name or a .toml file (default {DEFAULT_SCENARIO})",
    )
    sim.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    sim.add_argument(
        "--plot", type=Path, metavar="FILE.png", help="the picture (default sim-out/NAME.png)"
    )
    sim.add_argument(
        "--log", type=Path, metavar="FILE", help="the flight log (default sim-out/NAME.mcap)"
    )
    sim.add_argument(
        "--lockstep",
        action="store_true",
        help="the same core and simulator on a simulated clock, no sockets, fast",
    )
    _timing_option(sim)
    sim.add_argument(
        "--speed",
        type=_speed,
        metavar="X",
        help="with --lockstep: pace the flight at X times real time (default: as fast as it goes)",
    )
    sim.add_argument(
        "--instance",
        type=int,
        default=0,
        choices=range(0, 40),
        metavar="I",
        help="real time: the simulator's MAVLink ports 14580+I -> 14540+I (default 0)",
    )
    sim.add_argument(
        "--view",
        nargs="?",
        const=8765,
        type=int,
        metavar="PORT",
        help="serve the live view on ws://127.0.0.1:PORT (default 8765; 0: any free port)",
    )
    sim.add_argument(
        "--routers",
        type=int,
        default=2,
        choices=range(1, 9),
        metavar="N",
        help="a fleet in real time: the Zenoh routers it meets through (default 2)",
    )
    sim.add_argument(
        "--kill-router-after",
        type=_positive,
        metavar="S",
        help="a fleet in real time: kill the first router S seconds after the first vehicle "
        "leaves its start",
    )
    sim.set_defaults(run=run_sim)

    suite = commands.add_parser(
        "suite",
        help=COMMANDS["suite"].help,
        description="Fly the shipped scenarios (or a folder of them) and N seeded random ones.",
    )
    suite.add_argument("--lockstep", action="store_true", help="simulated clock, in parallel")
    suite.add_argument("--scenarios", type=Path, metavar="DIR", help="a folder of .toml files")
    suite.add_argument("--seeds", type=int, default=0, metavar="N", help="random scenarios 0..N-1")
    suite.add_argument("--out", type=Path, default=Path("suite-out"), metavar="DIR")
    suite.add_argument(
        "--jobs",
        type=int,
        default=len(os.sched_getaffinity(0)),
        metavar="J",
        help="lockstep processes (default: one per CPU this process may run on)",
    )
    suite.add_argument(
        "--scenes",
        action="store_true",
        help="every lockstep log with the scene for Foxglove (default: only a failed flight's)",
    )
    _timing_option(suite)
    suite.set_defaults(run=run_suite)

    plot = commands.add_parser("plot", help=COMMANDS["plot"].help)
    plot.add_argument("log", type=Path, help="a flight log, e.g. sim-out/u-trap.mcap")
    plot.add_argument("--out", type=Path, metavar="FILE.png", help="default: beside the log")
    plot.add_argument("--json", action="store_true", help="print the log's summary as JSON")
    plot.set_defaults(run=run_plot)


def _timing_option(parser: Any) -> None:
    from sim.timing import PROFILES

    parser.add_argument(
        "--timing",
        choices=sorted(PROFILES),
        default="realistic",
        help="with --lockstep: what real time does to the core, seeded (default realistic: "
        "this machine on loopback; ideal: none of it; harsh: a busy small computer)",
    )


SPEEDS = (0.01, 10_000.0)


def _speed(text: str) -> float:
    """A pace between 1/100 and 10 000 times real time."""
    value = _positive(text)
    if not SPEEDS[0] <= value <= SPEEDS[1]:
        raise argparse.ArgumentTypeError(f"{text!r}: give a pace from {SPEEDS[0]} to {SPEEDS[1]:g}")
    return value


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: give a positive number, e.g. 1 or 4")
    return value


def _report(summary: Any, as_json: bool, extra: dict[str, str]) -> None:
    from sim.summary import describe

    if as_json:
        print(json.dumps(summary.model_dump() | extra))
    else:
        print(describe(summary))
        for name, where in extra.items():
            print(f"{LABELS[name]}: {where}")


def run_sim(args: argparse.Namespace) -> int:
    if args.speed is not None and not args.lockstep:
        raise InputError(
            "--speed paces a --lockstep flight; the real-time flight runs the real MAVSDK and "
            "Zenoh on the wall clock, whose timeouts are wall-clock seconds"
        )
    from sim import flight
    from sim.flight_plot import plot_flight
    from sim.scenario import FleetScenario, load_any, resolve
    from sim.summary import summarize

    path = resolve(args.scenario)
    scenario, _ = load_any(path)  # a bad file is one line, before anything starts
    signal.signal(signal.SIGTERM, as_ctrl_c)  # a stop request ends the flight like Ctrl-C
    if isinstance(scenario, FleetScenario):
        return _run_fleet(args, scenario, path)
    name = scenario.name
    plot = (args.plot or OUT / f"{name}.png").resolve()
    log_path = (args.log or OUT / f"{name}.mcap").resolve()
    mode: Mode = "lockstep" if args.lockstep else "realtime"
    print(f"flying {name} ({mode}); Ctrl-C stops it", file=sys.stderr, flush=True)
    view = _open_view(args.view)
    progress = flight.FlightProgress(scenario)
    try:
        log = flight.fly(
            scenario,
            path.parent,
            mode,
            log_path,
            args.instance,
            args.speed,
            progress,
            args.timing,
            view.show if view is not None else None,
        )
    except KeyboardInterrupt:
        log = None
    finally:
        if view is not None:
            view.close()
    progress.done()
    interrupted = log is None
    if log is None:
        print("interrupted: everything is shut down", file=sys.stderr)
        if not log_path.exists():
            return 130
        from companion.shell.flight_log import read

        log = read(log_path)  # judge what flew
    summary = summarize(log)
    plot.parent.mkdir(parents=True, exist_ok=True)
    plot_flight(log, summary, plot)
    _report(summary, args.json, {"plot": str(plot), "log": str(log_path)})
    if interrupted:
        return 130
    return 0 if summary.reached and summary.safe else 1


def _run_fleet(args: argparse.Namespace, scenario: Any, path: Path) -> int:
    """A fleet (``[[vehicles]]``): in lockstep every vehicle's core on one clock; in real time a
    simulator and a ``companion run`` per vehicle, through Zenoh routers."""
    for given, option in ((args.view, "--view"), (args.log, "--log"), (args.speed, "--speed")):
        if given is not None:
            raise InputError(f"{option} is for one vehicle; a fleet gives its summary and picture")
    n = len(scenario.vehicles)
    mode = "lockstep" if args.lockstep else f"real time, {args.routers} routers"
    print(f"flying {scenario.name} ({n} vehicles, {mode}); Ctrl-C stops it", file=sys.stderr)

    def progress(t: float, finished: int) -> None:
        print(f"{t:6.1f} s  {finished}/{n} finished", file=sys.stderr, flush=True)

    plot = (args.plot or OUT / f"{scenario.name}.png").resolve()
    plot.parent.mkdir(parents=True, exist_ok=True)
    if not args.lockstep:
        return _run_fleet_realtime(args, scenario, path, progress, plot)
    from sim import fleet

    flown = fleet.fly(scenario, path.parent, args.timing, on_progress=progress)
    from sim.fleet_plot import plot_fleet

    summary = fleet.summarize_fleet(flown, args.timing)
    plot_fleet(flown, summary, path.parent, plot)
    if args.json:
        print(json.dumps(summary.model_dump() | {"plot": str(plot)}))
    else:
        print(fleet.describe_fleet(summary))
        print(f"picture: {plot}")
    return 0 if summary.success else 1


def _run_fleet_realtime(
    args: argparse.Namespace, scenario: Any, path: Path, progress: Any, plot: Path
) -> int:
    import dataclasses

    from sim import fleet_realtime

    outcome = fleet_realtime.fly(
        scenario, path.parent, args.instance, args.routers, args.kill_router_after, progress, plot
    )
    if args.json:
        print(json.dumps(dataclasses.asdict(outcome) | {"plot": str(plot)}))
    else:
        print(fleet_realtime.describe(outcome))
        print(f"picture: {plot}")
    return 0 if outcome.success else 1


def _open_view(port: int | None) -> Any:
    """The live view on ``port`` (None: no view), announced in one line."""
    if port is None:
        return None
    if not 0 <= port <= 65535:
        raise InputError(f"--view {port}: give a port 1-65535, or 0 for any free one")
    from companion.shell.live_view import LiveView

    try:
        view = LiveView(port)
    except RuntimeError as exc:  # foxglove's FoxgloveError: "Failed to bind port: ..."
        raise InputError(f"--view {port}: cannot serve the live view: {exc}") from None
    print(
        f"live view: {view.url} (in Foxglove: Open connection, Foxglove WebSocket)",
        file=sys.stderr,
        flush=True,
    )
    return view


def as_ctrl_c(signum: int, frame: FrameType | None) -> None:
    """SIGTERM handled by whatever handles Ctrl-C now: during a real-time flight, asyncio's
    runner, which cancels the flight. A KeyboardInterrupt raised here instead lands wherever the
    loop is, once inside a future's lock before its ``with`` began: the lock stayed held, and at
    exit the interpreter waited for ever on the executor thread that wanted it."""
    handler = signal.getsignal(signal.SIGINT)
    if not callable(handler):  # Ctrl-C ignored (a background job of a script): stop all the same
        raise KeyboardInterrupt
    handler(signal.SIGINT, frame)


def run_suite(args: argparse.Namespace) -> int:
    if args.seeds < 0 or args.jobs < 1:
        raise InputError("--seeds needs N >= 0 and --jobs J >= 1")
    if args.scenarios is not None and not args.scenarios.is_dir():
        raise InputError(f"--scenarios {args.scenarios}: not a folder of .toml scenario files")
    from companion.cli.progress import ProgressBar
    from sim import workers

    signal.signal(signal.SIGTERM, as_ctrl_c)  # a stop request ends the suite like Ctrl-C
    if args.lockstep and args.jobs > 1:
        workers.start()  # its imports while this process makes its own
    from sim import suite, suite_plot

    cases = suite.entries(args.scenarios, args.seeds)
    if not cases:
        raise InputError(f"no scenario files (*.toml) in {args.scenarios}")
    mode: Mode = "lockstep" if args.lockstep else "realtime"
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    timing = f" ({args.timing} timing)" if args.lockstep else ""
    print(f"{len(cases)} scenarios, {mode}{timing}; logs in {out / 'logs'}", file=sys.stderr)
    progress = ProgressBar()
    results = suite.run(cases, mode, out / "logs", args.jobs, progress, args.timing, args.scenes)
    ok, line = suite.verdict(results)
    suite.write_csv(results, out / "suite.csv")
    suite_plot.plot_suite(results, out / "suite.png", f"suite ({mode}): {line}")
    print(suite.table(results))
    print(line)
    print(f"table: {(out / 'suite.csv').resolve()}\npicture: {(out / 'suite.png').resolve()}")
    return 0 if ok else 1


def run_plot(args: argparse.Namespace) -> int:
    from companion.shell.flight_log import read
    from sim.flight_plot import plot_flight
    from sim.summary import summarize

    log = read(args.log)
    summary = summarize(log)
    out = args.out or args.log.with_suffix(".png")
    plot_flight(log, summary, out)
    _report(summary, args.json, {"plot": str(out.resolve())})
    return 0
