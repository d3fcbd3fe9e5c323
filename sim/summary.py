"""What a simulated flight achieved, judged from its flight log against the true world.

The flight is the stretch from the first ``navigating`` tick to the tick that reached the goal
(or the last tick). Collisions and clearance come from the truth records (every physics step
while airborne): a collision is an entry of the vehicle's disc into an obstacle, counted once
until it leaves again. A stall is a stretch while navigating in which the vehicle moves slower
than ``STALL_SPEED_MPS`` more than ``STALL_DISTANCE_M`` from the goal: hovering away from the
goal is a failure like a collision. Stalls are counted from the first tick the autopilot follows
(OFFBOARD): before it, the companion streams the offboard warm-up to a vehicle holding still.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pydantic import BaseModel

from companion.errors import FlightLogError
from companion.shell.flight_log import FlightLog
from sim.optimal import Reference
from sim.scenario import Scenario, build_world

FAILSAFE_REASONS = frozenset(
    {
        "obstacles_stale",
        "obstacles_lost",
        "non_finite",
        "outside_window",
        "no_free_cell",
        "no_path",
        "fleet_isolated",
    }
)
"""Reason codes of a degraded tick (pipeline.py, navigator.py, governor.py, companion.py)."""
FAILSAFE_STATES = frozenset({"failsafe_hold"})
STALL_SPEED_MPS = 0.2
STALL_DISTANCE_M = 1.0


class Summary(BaseModel):
    scenario: str
    mode: str
    timing: str | None
    radius_m: float
    reached: bool
    collisions: int
    min_clearance_m: float | None
    time_s: float
    path_length_m: float
    optimal_length_m: float | None
    """None: the goal cannot be reached on the true world."""
    length_ratio: float | None
    virtual_obstacles: int
    failsafes: list[str]
    tick_p99_ms: float | None
    setpoint_rate_hz: float
    longest_stall_s: float
    """The longest stretch navigating, slower than 0.2 m/s, more than 1 m from the goal, once
    the autopilot followed."""

    @property
    def reachable(self) -> bool:
        return self.optimal_length_m is not None

    @property
    def safe(self) -> bool:
        return self.collisions == 0


def scenario_of(log: FlightLog) -> Scenario:
    if log.header.scenario is None:
        raise FlightLogError(
            f"a {log.header.mode} log has no scenario to judge it against: open it in Foxglove"
        )
    return Scenario.model_validate(log.header.scenario)


def shared_references(logs: Sequence[FlightLog]) -> list[Reference]:
    """Each log's reference, one for all the logs of one world (a fleet's) with one radius and
    resolution; the world is rebuilt from the first scenario's header."""
    scenarios = [scenario_of(log) for log in logs]
    world = build_world(scenarios[0], Path("/"))  # the header's map path is absolute
    ends = [p for s in scenarios for p in (s.vehicle.start, s.goal.position)]
    resolution = [log.header.resolution_m for log in logs]
    kinds = [(s.vehicle.radius_m, r) for s, r in zip(scenarios, resolution, strict=True)]
    shared = {kind: Reference(world, ends, *kind) for kind in set(kinds)}
    return [shared[kind] for kind in kinds]


def summarize(log: FlightLog, reference: Reference | None = None) -> Summary:
    """Judge the flight in ``log`` against ``reference``, by default its own."""
    scenario = scenario_of(log)
    reference = reference or shared_references([log])[0]
    v = scenario.vehicle
    start = next((r.t for r in log.ticks if r.state == "navigating"), 0.0)
    done = next((r for r in log.ticks if r.reached), None)
    end = done.t if done is not None else (log.ticks[-1].t if log.ticks else 0.0)
    flown = np.array([r.position[:2] for r in log.truth if start <= r.t <= end]).reshape(-1, 2)
    path = float(np.hypot(*np.diff(flown, axis=0).T).sum()) if len(flown) > 1 else 0.0
    clearances = [r.clearance_m for r in log.truth if r.clearance_m is not None]
    inside = np.array(
        [r.clearance_m is not None and r.clearance_m < v.radius_m for r in log.truth], dtype=bool
    )
    collisions = int(np.count_nonzero(inside & ~np.concatenate(([False], inside[:-1]))))
    optimal = reference.length(v.start, scenario.goal.position)
    sent = [r for r in log.ticks if r.setpoint is not None and start <= r.t <= end]
    codes = {c for r in log.ticks for c in r.reasons} & FAILSAFE_REASONS
    codes |= {r.state for r in log.ticks} & FAILSAFE_STATES
    ticks = sorted(r.tick_ms for r in log.ticks if start <= r.t <= end)
    duration = end - start
    followed = next((r.t for r in log.ticks if r.t >= start and r.flight_mode == "OFFBOARD"), start)
    stall = longest_stall(log, scenario.goal.position, followed, end)
    return Summary(
        scenario=scenario.name,
        mode=log.header.mode,
        timing=log.header.timing,
        radius_m=v.radius_m,
        reached=done is not None,
        collisions=collisions,
        min_clearance_m=round(min(clearances), 3) if clearances else None,
        time_s=round(duration, 2),
        path_length_m=round(path, 2),
        optimal_length_m=round(optimal, 2) if optimal is not None else None,
        length_ratio=round(path / optimal, 3) if optimal and done is not None else None,
        virtual_obstacles=sum(len(r.virtual) for r in log.ticks),
        failsafes=sorted(codes),
        tick_p99_ms=round(ticks[min(len(ticks) - 1, int(0.99 * len(ticks)))], 2) if ticks else None,
        setpoint_rate_hz=round(len(sent) / duration, 1) if duration > 0 else 0.0,
        longest_stall_s=round(stall, 2),
    )


def longest_stall(log: FlightLog, goal: tuple[float, float], start: float, end: float) -> float:
    """The longest run of truth samples in ``[start, end]``, the latest tick navigating, slower
    than :data:`STALL_SPEED_MPS` and farther than :data:`STALL_DISTANCE_M` from ``goal``."""
    truth = [r for r in log.truth if start <= r.t <= end]
    if not truth or not log.ticks:
        return 0.0
    t = np.array([r.t for r in truth])
    position = np.array([r.position[:2] for r in truth])
    speed = np.array([r.speed_mps for r in truth])
    tick_t = np.array([r.t for r in log.ticks])
    navigating = np.array([r.state == "navigating" for r in log.ticks])
    latest = np.clip(np.searchsorted(tick_t, t, side="right") - 1, 0, len(tick_t) - 1)
    far = np.hypot(*(position - np.asarray(goal)).T) > STALL_DISTANCE_M
    stalled = navigating[latest] & far & (speed < STALL_SPEED_MPS)
    longest, began = 0.0, None
    for k, now in enumerate(t):
        if stalled[k]:
            began = now if began is None else began
            longest = max(longest, now - began)
        else:
            began = None
    return float(longest)


def describe(s: Summary) -> str:
    """The summary for a person, a few lines."""
    outcome = "reached the goal" if s.reached else "did NOT reach the goal"
    clearance = f"{s.min_clearance_m:.2f} m" if s.min_clearance_m is not None else "-"
    optimal = (
        f"{s.optimal_length_m:.1f} m optimal, ratio {s.length_ratio:.2f}"
        if s.optimal_length_m is not None and s.length_ratio is not None
        else (
            "no path exists"
            if s.optimal_length_m is None
            else f"{s.optimal_length_m:.1f} m optimal"
        )
    )
    p99 = f"{s.tick_p99_ms:.1f} ms" if s.tick_p99_ms is not None else "-"
    failsafes = ", ".join(s.failsafes) or "none"
    return "\n".join(
        (
            f"{s.scenario} ({s.mode}): {outcome} in {s.time_s:.1f} s",
            f"  path {s.path_length_m:.1f} m ({optimal})",
            f"  collisions {s.collisions}, min clearance {clearance}",
            f"  virtual obstacles {s.virtual_obstacles}, failsafes {failsafes}",
            f"  tick p99 {p99}, setpoints {s.setpoint_rate_hz:.1f} Hz, "
            f"longest stall {s.longest_stall_s:.1f} s",
        )
    )
