"""The fleet: this vehicle's state and intent for its neighbours, its neighbours as tracks.

Every vehicle publishes where it is and the path it means to fly for the next few seconds
(:class:`FleetState`) on a key that names the spatial cell it is in,
``<prefix>/cell/<i>/<j>/<id>/state`` (``i = floor(north / cell_m)``, ``j = floor(east /
cell_m)``), and subscribes to the 3 x 3 cells around its own, re-declared as it moves: with
``cell_m`` at least half the planning window, every vehicle the window can hold is heard, and
what a vehicle receives grows with its neighbours, not with the fleet.

Right of way is the order of the ids (the smaller stands on). A vehicle **gives way** to a
neighbour before it: it paints that neighbour's intent, swept from where the neighbour is now to
the end of its horizon and grown by the neighbour's radius and stated uncertainty, and plans
around it. A neighbour after it is painted only as its disc: the stand-on vehicle keeps its plan
and the give-way keeps out of it. A total order has no cycle, so two companions never wait for
each other forever; and of any pair only one swerves, so they never both swerve into each
other (reciprocal velocity obstacles would need a velocity-space planner beside the field; a
priority is one more layer on the grid the field already descends).

Times: a message is dated by its arrival on this vehicle's clock (the sender's clock is not
ours); its intent is timed from then. A neighbour not heard for ``stale_after_s``, or whose
liveliness ended, is a disc at its last position that grows at ``max_speed_mps`` with age,
and is forgotten after ``forget_after_s``. All vehicles share one local frame (a common origin).
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import ConfigDict, Field, ValidationError

from companion.core.cadence import Cadence
from companion.core.section import Section
from companion.core.types import TrackEstimate
from companion.core.wire import Vector2, WireModel

CELL_WORD = "cell"
"""The key level under the prefix that holds the fleet's cells (no vehicle may be named so)."""
MAX_INTENT_POINTS = 32
STRAIGHT_M = 0.1
"""An intent point this close to the straight line past it is not a corner [m]."""
SOURCE_PREFIX = "fleet."
"""A neighbour's tracks carry the source ``fleet.<id>``."""

Cell = tuple[int, int]
Corner = tuple[float, float, float]
"""``[t, north, east]`` of an intent point."""


class FleetSection(Section):
    """Sharing the sky: this vehicle's state for the others, theirs as tracks."""

    enabled: bool = Field(False, description="publish state and intent, avoid the neighbours")
    period_s: float = Field(0.1, gt=0, le=5, description="state and intent published every [s]")
    cell_m: float = Field(
        30.0, gt=0, le=10_000, description="side of the key's spatial cells (>= half the window)"
    )
    intent_horizon_s: float = Field(
        3.0, gt=0, le=10, description="the intent covers the next [s] of the plan"
    )
    intent_step_s: float = Field(0.5, gt=0, le=5, description="time between intent points [s]")
    uncertainty_m: float = Field(
        0.1, ge=0, le=10, description="this vehicle's stated position uncertainty [m]"
    )
    stale_after_s: float = Field(
        0.5, gt=0, le=10, description="a neighbour not heard this long is a growing disc [s]"
    )
    forget_after_s: float = Field(
        10.0, gt=0, le=120, description="a neighbour not heard this long is forgotten [s]"
    )
    max_speed_mps: float = Field(
        5.0, gt=0, le=50, description="how fast a stale neighbour may be moving [m/s]"
    )
    max_neighbours: int = Field(32, ge=1, le=1024, description="neighbours followed at most")
    max_payload_bytes: int = Field(
        4096, ge=256, le=65536, description="a larger fleet message is refused unread"
    )
    members: list[str] = Field(
        default_factory=list,
        description="the other vehicles' ids (and Zenoh identities); empty: any vehicle",
        max_length=1024,
    )
    when_isolated: Literal["hold", "continue"] = Field(
        "hold",
        description="with no router to hear the fleet through: hold where it is until one is "
        "back, or continue among its neighbours' stale discs",
    )


class FleetState(WireModel):
    """One vehicle's state and intent (``<prefix>/cell/<i>/<j>/<id>/state``), local NED."""

    schema_name: Literal["companion.fleet_state/1"] = Field(
        "companion.fleet_state/1", alias="schema"
    )
    vehicle: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_-]+$")
    position_m: Vector2
    velocity_mps: Vector2
    radius_m: float = Field(gt=0, le=10)
    uncertainty_m: float = Field(ge=0, le=10)
    state: str = Field(max_length=32)
    intent: tuple[tuple[float, float, float], ...] = Field(max_length=MAX_INTENT_POINTS)
    """``[t, north, east]``: where it means to be ``t`` seconds after this message [s, m]."""

    model_config = ConfigDict(populate_by_name=True)


def cell_of(north: float, east: float, cell_m: float) -> Cell:
    return (math.floor(north / cell_m), math.floor(east / cell_m))


def state_key(prefix: str, cell: Cell, vehicle: str) -> str:
    return f"{prefix}/{CELL_WORD}/{cell[0]}/{cell[1]}/{vehicle}/state"


def around(cell: Cell) -> list[Cell]:
    """The 3 x 3 cells a vehicle in ``cell`` listens to."""
    return [(cell[0] + di, cell[1] + dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)]


def hears(listener: Cell, sender: Cell) -> bool:
    """Whether a vehicle in cell ``listener`` is subscribed to cell ``sender`` (3 x 3 around)."""
    return abs(listener[0] - sender[0]) <= 1 and abs(listener[1] - sender[1]) <= 1


def neighbourhood(prefix: str, cell: Cell) -> list[str]:
    """The key expressions to subscribe to from ``cell``: one per cell around it."""
    return [f"{prefix}/{CELL_WORD}/{i}/{j}/*/state" for i, j in around(cell)]


def parse_key(key: str) -> tuple[Cell, str] | None:
    """The cell and vehicle of a fleet state key, or None for any other key."""
    parts = key.split("/")
    if len(parts) < 6 or parts[-1] != "state" or parts[-5] != CELL_WORD:
        return None
    try:
        return (int(parts[-4]), int(parts[-3])), parts[-2]
    except ValueError:
        return None


def intent_along(
    path: Sequence[tuple[float, float]],
    start: tuple[float, float],
    speed_mps: float,
    horizon_s: float,
    step_s: float,
) -> tuple[tuple[float, float, float], ...]:
    """Timed points along ``path`` from ``start`` at ``speed_mps``, every ``step_s`` to
    ``horizon_s`` (the path's end held once reached); just ``start`` when not moving."""
    points = np.array([start, *path], dtype=np.float64)
    legs = np.hypot(*np.diff(points, axis=0).T)
    reach = np.concatenate(([0.0], np.cumsum(legs)))
    times = np.arange(0.0, horizon_s + 1e-9, step_s)[:MAX_INTENT_POINTS]
    if speed_mps < 0.05 or reach[-1] < 1e-6:
        return ((0.0, round(start[0], 3), round(start[1], 3)),)
    along = np.minimum(times * speed_mps, reach[-1])
    north = np.interp(along, reach, points[:, 0])
    east = np.interp(along, reach, points[:, 1])
    return tuple(
        (round(float(t), 3), round(float(n), 3), round(float(e), 3))
        for t, n, e in zip(times, north, east, strict=True)
    )


@dataclass
class Neighbour:
    state: FleetState
    heard_s: float
    corners: tuple[Corner, ...]
    """Its intent where it turns (``_corners``), what is swept."""
    alive: bool = True


@dataclass
class Fleet:
    """The neighbours this vehicle has heard, judged and bounded; ``now`` comes in."""

    config: FleetSection
    vehicle: str
    prefix: str

    def __post_init__(self) -> None:
        self.neighbours: dict[str, Neighbour] = {}
        self.rejected: dict[str, int] = {}
        self.received = 0
        self.received_bytes = 0
        self.sends = Cadence(self.config.period_s)
        self.isolated = False
        """No router to hear the fleet through (the shell's word): the neighbours go stale."""

    # -- what comes in ------------------------------------------------------------------------

    @property
    def holding(self) -> bool:
        """Isolated, and told to hold then (``when_isolated``)."""
        return self.isolated and self.config.when_isolated == "hold"

    def take(self, key: str, payload: bytes, now: float) -> str | None:
        """Judge one message on a fleet key: None when taken, else why not (counted)."""
        self.received += 1
        self.received_bytes += len(payload)
        why = self._judge(key, payload, now)
        if why is not None:
            kind = why.split(":", 1)[0]
            self.rejected[kind] = self.rejected.get(kind, 0) + 1
        return why

    def _judge(self, key: str, payload: bytes, now: float) -> str | None:
        c = self.config
        parsed = parse_key(key)
        if parsed is None:
            return f"not_fleet_key: {key[:80]!r} is not <prefix>/cell/<i>/<j>/<id>/state"
        cell, sender = parsed
        if len(payload) > c.max_payload_bytes:
            return f"too_large: {len(payload)} bytes > {c.max_payload_bytes}"
        try:
            state = FleetState.model_validate(json.loads(payload))
        except (ValueError, UnicodeDecodeError, RecursionError, ValidationError) as exc:
            return f"invalid: {str(exc).splitlines()[0][:120]}"
        if state.vehicle != sender:
            return f"identity: the message says {state.vehicle!r}, its key {sender!r}"
        if sender == self.vehicle:
            return None  # our own, heard back: nothing to avoid
        if c.members and sender not in c.members:
            return f"unknown_vehicle: {sender!r} is not one of fleet.members"
        if cell_of(*state.position_m, c.cell_m) != cell:
            return f"wrong_cell: {list(state.position_m)} is not in cell {list(cell)}"
        times = [p[0] for p in state.intent]
        if any(b <= a for a, b in itertools.pairwise(times)) or any(
            not 0 <= t <= 10 for t in times
        ):
            return "intent: times must increase, within 0-10 s"
        if sender not in self.neighbours and len(self.neighbours) >= c.max_neighbours:
            oldest = min(self.neighbours, key=lambda v: self.neighbours[v].heard_s)
            if now - self.neighbours[oldest].heard_s < c.stale_after_s:
                return f"too_many: {c.max_neighbours} neighbours are live"
            del self.neighbours[oldest]
        self.neighbours[sender] = Neighbour(state, now, _corners(state.intent))
        return None

    def lost(self, vehicle: str) -> None:
        """Its liveliness ended: from now on a stale disc."""
        if vehicle in self.neighbours:
            self.neighbours[vehicle].alive = False

    # -- what the planner paints --------------------------------------------------------------

    def tracks(self, now: float, near: Vector2, reach_m: float) -> list[TrackEstimate]:
        """Every neighbour within ``reach_m`` of ``near`` as tracks: the intent of those this
        vehicle gives way to, swept (its straight stretches one sweep each); the others'
        discs; the stale ones' discs grown with age."""
        c = self.config
        for name in [v for v, n in self.neighbours.items() if now - n.heard_s > c.forget_after_s]:
            del self.neighbours[name]
        out: list[TrackEstimate] = []
        for n, (name, neighbour) in enumerate(sorted(self.neighbours.items())):
            s, age = neighbour.state, max(now - neighbour.heard_s, 0.0)
            stale = age > c.stale_after_s or not neighbour.alive
            grow = (c.max_speed_mps if stale else math.hypot(*s.velocity_mps)) * age
            radius = s.radius_m + s.uncertainty_m + grow + STRAIGHT_M
            points = [_at(s, age)]
            if not stale and name < self.vehicle:  # it stands on: keep out of its way
                points += [(p[1], p[2]) for p in neighbour.corners if p[0] > age]
            if min(math.dist(near, p) for p in points) - radius > reach_m:
                continue
            base = -1 - n * (MAX_INTENT_POINTS + 1)
            if len(points) == 1:
                out.append(_disc(base, name, s, points[0], (0.0, 0.0), radius, age, now))
            for k, (a, b) in enumerate(itertools.pairwise(points)):
                sweep = (b[0] - a[0], b[1] - a[1])
                out.append(_disc(base - k, name, s, a, sweep, radius, age, now))
        return out

    # -- what goes out ------------------------------------------------------------------------

    def due(self, now: float) -> bool:
        """Whether this tick sends, every ``period_s`` (:class:`Cadence`)."""
        return self.sends.due(now)

    def message(
        self,
        position: Vector2,
        velocity: Vector2,
        radius_m: float,
        state: str,
        path: Sequence[tuple[float, float]],
        speed_mps: float,
    ) -> tuple[str, dict[str, Any]]:
        """The key and body of this vehicle's state and intent (its plan flown at ``speed``)."""
        c = self.config
        body = FleetState(
            vehicle=self.vehicle,
            position_m=(round(position[0], 3), round(position[1], 3)),
            velocity_mps=(round(velocity[0], 3), round(velocity[1], 3)),
            radius_m=radius_m,
            uncertainty_m=c.uncertainty_m,
            state=state,
            intent=intent_along(path, position, speed_mps, c.intent_horizon_s, c.intent_step_s),
        )
        key = state_key(self.prefix, cell_of(*position, c.cell_m), self.vehicle)
        return key, body.model_dump(by_alias=True)

    def cell(self, position: Vector2) -> Cell:
        return cell_of(*position, self.config.cell_m)

    def listens_to(self, position: Vector2, key: str) -> bool:
        """Whether a vehicle at ``position`` is subscribed to ``key`` (its 3 x 3 cells)."""
        parsed = parse_key(key)
        return parsed is not None and hears(self.cell(position), parsed[0])

    def status(self, now: float) -> dict[str, Any]:
        return {
            "neighbours": len(self.neighbours),
            "stale": sum(
                now - n.heard_s > self.config.stale_after_s or not n.alive
                for n in self.neighbours.values()
            ),
            "received": self.received,
            "rejected": dict(self.rejected),
            "isolated": self.isolated,
        }


def _at(s: FleetState, age: float) -> Vector2:
    """Where the intent puts the neighbour ``age`` seconds after its message (its last point
    after the horizon; its stated position without an intent)."""
    if not s.intent:
        return s.position_m
    t, north, east = np.array(s.intent).T
    return (float(np.interp(age, t, north)), float(np.interp(age, t, east)))


def _corners(intent: Sequence[tuple[float, float, float]]) -> tuple[Corner, ...]:
    """The intent's points without those within ``STRAIGHT_M`` of the straight sweep past
    them (the discs are grown by as much, so the sweeps still cover the path) or repeated."""
    distinct = [p for k, p in enumerate(intent) if k == 0 or p[1:] != intent[k - 1][1:]]
    kept = [0]
    for k in range(1, len(distinct) - 1):
        (_, an, ae), (_, bn, be) = distinct[kept[-1]], distinct[k + 1]
        dn, de = bn - an, be - ae
        length2 = max(dn * dn + de * de, 1e-12)
        for _, pn, pe in distinct[kept[-1] + 1 : k + 1]:
            t = min(max(((pn - an) * dn + (pe - ae) * de) / length2, 0.0), 1.0)
            if math.hypot(pn - an - t * dn, pe - ae - t * de) > STRAIGHT_M:
                kept.append(k)
                break
    if len(distinct) > 1:
        kept.append(len(distinct) - 1)
    return tuple(distinct[k] for k in kept)


def _disc(
    track_id: int,
    name: str,
    s: FleetState,
    at: Vector2,
    sweep: Vector2,
    radius: float,
    age: float,
    now: float,
) -> TrackEstimate:
    """A neighbour's disc at ``at``, swept by ``sweep``, as the grid paints tracks."""
    return TrackEstimate(
        track_id,
        at,
        s.velocity_mps,
        np.zeros((4, 4)),
        (2 * radius, 2 * radius),
        "circle",
        True,
        age,
        1,
        (SOURCE_PREFIX + name,),
        now,
        sweep,
    )
