"""One simulated flight of a scenario, in real time or in lockstep, logged, with live progress."""

from __future__ import annotations

import asyncio
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal, TextIO

from companion.core.record import TickRecord
from companion.core.scene import Scene
from companion.shell.flight_log import FlightLog, FlightLogWriter
from sim import lockstep, realtime
from sim.companion_config import companion_config
from sim.recording import header_for
from sim.scenario import Scenario, build_world
from sim.timing import PROFILES

Mode = Literal["realtime", "lockstep"]
DEFAULT_TIMING = "realistic"
"""Lockstep's timing profile unless another is named: what real time does on this machine."""


def fly(
    scenario: Scenario,
    base: Path,
    mode: Mode,
    log_path: Path | None = None,
    instance: int = 0,
    speed: float | None = None,
    on_tick: Callable[[FlightLog, TickRecord], None] | None = None,
    timing: str = DEFAULT_TIMING,
    on_scene: Callable[[Scene], None] | None = None,
    scenes: bool = True,
) -> FlightLog:
    """Fly ``scenario`` (its map path relative to ``base``); the log also goes to ``log_path``,
    with the scene's channels unless ``scenes`` is False.

    ``speed`` paces a lockstep run at that multiple of real time, ``timing`` names its timing
    profile (``sim/timing.py``); ``instance`` picks the real-time simulator's MAVLink ports.
    ``on_tick`` sees the log so far and each new tick; ``on_scene`` each tick's scene.
    """
    world = build_world(scenario, base)
    resolution = companion_config(scenario).grid.resolution_m  # what lockstep and realtime fly
    header = header_for(scenario, base, mode, resolution, timing if mode == "lockstep" else None)
    with FlightLogWriter(header, log_path, scenes=scenes) as log:
        tick = (lambda r: on_tick(log.log, r)) if on_tick is not None else None
        if mode == "lockstep":
            profile = PROFILES[timing]
            sink = both(log.scene_sink(log.epoch_s), on_scene)
            return lockstep.fly(
                scenario, world, log, speed=speed, on_tick=tick, timing=profile, on_scene=sink
            )
        return asyncio.run(realtime.fly(scenario, world, log, instance, tick, on_scene))


def both(
    first: Callable[[Scene], None] | None, second: Callable[[Scene], None] | None
) -> Callable[[Scene], None] | None:
    """One scene sink that hands each scene to ``first`` and ``second`` (either may be None)."""
    if first is None or second is None:
        return first or second

    def show(scene: Scene) -> None:
        first(scene)
        second(scene)

    return show


class FlightProgress:
    """The live line: time, state, distance to the goal, speed, nearest obstacle, escapes.

    Redrawn in place on a terminal (at most 10 times a second); elsewhere a line every
    ``every_s`` of flight time and at every change of state."""

    def __init__(
        self, scenario: Scenario, stream: TextIO = sys.stderr, every_s: float = 5.0
    ) -> None:
        self.goal = scenario.goal.position
        self.stream = stream
        self.tty = stream.isatty()
        self.every_s = every_s
        self.escapes = 0
        self.last_line = -math.inf
        self.last_draw = 0.0
        self.state = ""

    def __call__(self, log: FlightLog, r: TickRecord) -> None:
        self.escapes += len(r.virtual)
        changed = r.state != self.state
        self.state = r.state
        now = time.monotonic()
        if self.tty and (now - self.last_draw < 0.1 and not changed and not r.reached):
            return
        if not self.tty and not (changed or r.reached or r.t - self.last_line >= self.every_s):
            return
        self.last_draw, self.last_line = now, r.t
        truth = log.truth[-1] if log.truth else None
        where = truth.position if truth else r.position
        to_goal = (
            f"{math.hypot(where[0] - self.goal[0], where[1] - self.goal[1]):5.1f} m"
            if where
            else "    - "
        )
        clear = truth.clearance_m if truth else None
        nearest = f"{clear:5.1f} m" if clear is not None else "    - "
        speed = f"{truth.speed_mps:3.1f}" if truth else " - "
        text = (
            f"{r.t:6.1f} s  {r.state:<16} goal {to_goal}  speed {speed} m/s  "
            f"nearest {nearest}  escapes {self.escapes}"
        )
        self.stream.write(f"\r{text}\033[K" if self.tty else text + "\n")
        self.stream.flush()

    def done(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
