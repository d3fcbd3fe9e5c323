"""A fleet in lockstep: one core per vehicle on one simulated clock, their fleet messages
carried between them as Zenoh would carry them.

Each vehicle is a :class:`sim.lockstep.Flight` of its own member scenario (its start, goal, size
and sensor seed) with the same timing profile, built from the same configuration as its daemon
(``[fleet] enabled``). A tick's fleet publication goes to every other vehicle subscribed to its
key (the 3 x 3 cells around the receiver, as the daemon declares them), arriving after a report's
latency drawn from the receiver's timing, or lost at its loss rate. The judge measures what no
single vehicle can: the separation of every pair at every physics step (a contact is a pair
closer than the sum of their radii, counted once until they part).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel
from scipy.spatial.distance import pdist

from companion.core.companion import Arrival, TickOutputs
from companion.core.fleet import Cell, hears, parse_key
from companion.shell.flight_log import FlightLog, FlightLogWriter
from sim.companion_config import companion_config
from sim.lockstep import Flight, run
from sim.recording import header_for
from sim.scenario import FleetScenario, build_world
from sim.summary import Summary, shared_references, summarize
from sim.timing import PROFILES


@dataclass
class Separations:
    """Every pair's separation beyond the sum of radii, judged at each physics step."""

    radii: npt.NDArray[np.float64]
    names: list[str]
    closest_m: float = np.inf
    contacts: list[tuple[float, str, str]] = field(default_factory=list)
    over_time: list[tuple[float, float]] = field(default_factory=list)
    """The closest pair's separation beyond the sum of radii every 0.1 s: ``(t, metres)``."""

    def __post_init__(self) -> None:
        n = len(self.radii)
        i, j = np.triu_indices(n, 1)
        self.pairs = (i, j)
        self.reach = self.radii[i] + self.radii[j]
        self.inside = np.zeros(len(i), dtype=np.bool_)

    def judge(self, t: float, positions: npt.NDArray[np.float64]) -> None:
        margin = pdist(positions) - self.reach
        closest = float(margin.min())
        self.closest_m = min(self.closest_m, closest)
        if not self.over_time or t - self.over_time[-1][0] >= 0.1 - 1e-9:
            self.over_time.append((round(t, 2), round(closest, 3)))
        inside = margin < 0
        for k in np.nonzero(inside & ~self.inside)[0]:
            a, b = self.pairs[0][k], self.pairs[1][k]
            self.contacts.append((round(t, 2), self.names[a], self.names[b]))
        self.inside = inside


@dataclass
class Neighbourhoods:
    """How many others each vehicle's 3 x 3 key cells hold (the vehicles it hears), every 0.1 s:
    what its received traffic should follow, whatever the size of the fleet."""

    cell_m: float
    counted: npt.NDArray[np.float64] | None = None
    samples: int = 0
    last_t: float = -np.inf

    def judge(self, t: float, positions: npt.NDArray[np.float64]) -> None:
        if t - self.last_t < 0.1 - 1e-9:
            return
        self.last_t = t
        cells = np.floor(positions / self.cell_m)
        near = (np.abs(cells[:, None, :] - cells[None, :, :]) <= 1).all(axis=2)
        counts = near.sum(axis=1) - 1.0
        self.counted = counts if self.counted is None else self.counted + counts
        self.samples += 1

    @property
    def mean(self) -> float:
        """Others in a vehicle's neighbourhood, over vehicles and time."""
        return float(self.counted.mean() / self.samples) if self.counted is not None else 0.0


class FleetSummary(BaseModel):
    scenario: str
    timing: str
    vehicles: int
    reached: int
    collisions: int
    """Obstacle collisions, all vehicles."""
    contacts: int
    """Pairs of vehicles closer than the sum of their radii (each counted once until they part)."""
    closest_m: float
    """The smallest separation beyond the sum of radii of any pair at any time [m]."""
    longest_stall_s: float
    time_s: float
    """Until the last vehicle reached its goal (or the time limit) [s]."""
    mean_length_ratio: float | None
    received_per_vehicle_hz: float
    """Fleet messages each vehicle received per second of flight, on average."""
    neighbours_per_vehicle: float
    """Others in each vehicle's 3 x 3 key cells (those it hears), on average over the flight."""
    received_bytes_per_vehicle_hz: float
    cpu_per_vehicle: float
    """Each core's share of one CPU core at real time (its ticks' time over the flight's)."""
    members: list[Summary]

    @property
    def success(self) -> bool:
        return self.reached == self.vehicles and self.collisions == 0 and self.contacts == 0


@dataclass
class FleetFlight:
    scenario: FleetScenario
    logs: list[FlightLog]
    separations: Separations
    neighbours: Neighbourhoods
    received: list[tuple[int, int]]
    """Per vehicle: fleet messages and bytes it received."""
    duration_s: float


def fly(
    fleet: FleetScenario,
    base: Path,
    timing: str = "realistic",
    seed: int | None = None,
    on_progress: Callable[[float, int], None] | None = None,
    cooperative: bool = True,
) -> FleetFlight:
    """Fly every vehicle of ``fleet`` to its goal in lockstep (until all are finished);
    ``seed`` offsets every vehicle's timing draws, ``on_progress`` sees the clock and how many
    vehicles are finished now and then. Not ``cooperative``: the vehicles share nothing (each
    companion as it was before fleets), the baseline the fleet's figures are against."""
    world = build_world(fleet, base)
    members = fleet.members()
    profile = PROFILES[timing]
    flights = []
    for k, (member, spec) in enumerate(zip(members, fleet.vehicles, strict=True)):
        sharing = {"enabled": cooperative}
        config = companion_config(member, 0, vehicle={"id": spec.id}, fleet=sharing)
        header = header_for(member, base, "lockstep", config.grid.resolution_m, timing)
        log = FlightLogWriter(header)
        draws = None if seed is None else seed * 1000 + k
        flights.append(Flight(member, world, log, config, timing=profile, seed=draws))
    radii = np.array([m.vehicle.radius_m for m in members])
    separations = Separations(radii, [v.id for v in fleet.vehicles])
    neighbours = Neighbourhoods(config.fleet.cell_m)  # one cell size for the fleet
    last = [0.0]

    def step(t: float) -> None:
        positions = np.array([f.stub.state.position[:2] for f in flights])
        separations.judge(t, positions)
        neighbours.judge(t, positions)
        if on_progress is not None and t - last[0] >= 5.0:
            last[0] = t
            on_progress(t, sum(f.finished for f in flights))

    cells: list[Cell | None] = [None] * len(flights)  # where each listens: its last tick's cell

    def carry(sender: Flight, out: TickOutputs, now: float) -> None:
        k = flights.index(sender)
        tel = sender.core.telemetry
        if sender.core.fleet is not None and tel.has_position:
            cells[k] = sender.core.fleet.cell((float(tel.position[0]), float(tel.position[1])))
        for publication in out.publish:
            key = publication.key
            parsed = parse_key(key) if key is not None else None
            if key is None or parsed is None:
                continue
            payload = json.dumps(publication.body).encode()
            for receiver, cell in zip(flights, cells, strict=True):
                if receiver is sender or cell is None or not hears(cell, parsed[0]):
                    continue
                t = receiver.timing
                if receiver.rng.random() < t.report_loss:
                    continue
                delay = t.latency(receiver.rng, t.report_latency_s, t.report_jitter_s)
                receiver.deliver(Arrival("fleet", payload, now + delay, key))

    run(flights, fleet.time_limit_s, on_step=step, on_outputs=carry)
    received = [
        (f.core.fleet.received, f.core.fleet.received_bytes) if f.core.fleet else (0, 0)
        for f in flights
    ]
    duration = max((f.log.log.ticks[-1].t for f in flights if f.log.log.ticks), default=0.0)
    return FleetFlight(
        fleet, [f.log.log for f in flights], separations, neighbours, received, duration
    )


def summarize_fleet(flown: FleetFlight, timing: str) -> FleetSummary:
    references = shared_references(flown.logs)
    members = [summarize(log, ref) for log, ref in zip(flown.logs, references, strict=True)]
    ratios = [m.length_ratio for m in members if m.length_ratio is not None]
    airborne = flown.duration_s or 1.0
    ticks_s = sum(r.tick_ms for log in flown.logs for r in log.ticks) / 1e3
    n = len(members)
    return FleetSummary(
        scenario=flown.scenario.name,
        timing=timing,
        vehicles=n,
        reached=sum(m.reached for m in members),
        collisions=sum(m.collisions for m in members),
        contacts=len(flown.separations.contacts),
        closest_m=round(flown.separations.closest_m, 3),
        longest_stall_s=max(m.longest_stall_s for m in members),
        time_s=round(max(m.time_s for m in members), 2),
        mean_length_ratio=round(float(np.mean(ratios)), 3) if ratios else None,
        received_per_vehicle_hz=round(sum(r[0] for r in flown.received) / n / airborne, 1),
        neighbours_per_vehicle=round(flown.neighbours.mean, 2),
        received_bytes_per_vehicle_hz=round(sum(r[1] for r in flown.received) / n / airborne),
        cpu_per_vehicle=round(ticks_s / n / airborne, 4),
        members=members,
    )


def describe_fleet(s: FleetSummary) -> str:
    """The fleet's summary for a person, a few lines."""
    ratio = f"{s.mean_length_ratio:.2f}" if s.mean_length_ratio is not None else "-"
    return "\n".join(
        (
            f"{s.scenario} (lockstep, {s.timing}): {s.reached}/{s.vehicles} vehicles reached "
            f"their goals in {s.time_s:.1f} s",
            f"  inter-vehicle contacts {s.contacts}, closest pair {s.closest_m:+.2f} m beyond "
            f"the sum of radii; obstacle collisions {s.collisions}",
            f"  longest stall {s.longest_stall_s:.1f} s, mean length / optimal {ratio}",
            f"  per vehicle: {s.received_per_vehicle_hz:.1f} fleet messages/s "
            f"({s.received_bytes_per_vehicle_hz / 1e3:.1f} kB/s) from "
            f"{s.neighbours_per_vehicle:.1f} neighbours in its cells, "
            f"{100 * s.cpu_per_vehicle:.1f} % of a core",
        )
    )
