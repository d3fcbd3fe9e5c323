"""The flight log: one JSON object per line, so a run can be replayed, judged and plotted later.

Line 1 is a :class:`Header`; then, in time order per kind, a :class:`TickRecord` for every control
tick (what the companion knew and did) and, in simulation, a :class:`TruthRecord` for every
physics step (where the vehicle really was). Times are seconds since the world's clock started.
``docs/flight-log.md`` is the contract. Reading checks every line and names the first bad one.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Annotated, Any, Literal

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from companion.governor import Setpoint
from companion.pipeline import Tick
from companion.rolling_grid import RollingGrid
from companion.tracker import TrackEstimate

FORMAT: Literal["companion.flightlog/1"] = "companion.flightlog/1"
Vector2 = tuple[float, float]
Vector3 = tuple[float, float, float]


class Record(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Header(Record):
    kind: Literal["header"] = "header"
    format: Literal["companion.flightlog/1"] = FORMAT
    mode: Literal["realtime", "lockstep"]
    created: str = Field(description="ISO 8601, UTC")
    resolution_m: float = Field(gt=0, description="the planning grid's cell size")
    scenario: dict[str, Any] = Field(description="the scenario flown, its map path absolute")


class SetpointRecord(Record):
    position: Vector3
    velocity: Vector3
    yaw: float


class TickRecord(Record):
    kind: Literal["tick"] = "tick"
    t: float
    state: str = Field(description="the mission state (companion/mission.py Mode)")
    position: Vector3 | None = Field(description="the vehicle as the companion knew it, NED [m]")
    velocity: Vector3 | None = Field(description="null until the autopilot has said")
    setpoint: SetpointRecord | None = Field(description="what was sent; null when none was")
    local_goal: Vector2 | None
    reasons: tuple[str, ...]
    virtual: tuple[Vector2, ...] = Field(description="virtual obstacles placed this tick")
    tracks: tuple[Vector3, ...] = Field(
        description="confirmed tracks: north, east, larger extent [m]"
    )
    tick_ms: float = Field(ge=0, description="compute time of the tick")
    reached: bool


class TruthRecord(Record):
    kind: Literal["truth"] = "truth"
    t: float
    position: Vector3
    speed_mps: float = Field(ge=0, description="horizontal")
    clearance_m: float = Field(description="to the nearest true obstacle surface")


BODY: TypeAdapter[TickRecord | TruthRecord] = TypeAdapter(
    Annotated[TickRecord | TruthRecord, Field(discriminator="kind")]
)


@dataclass
class FlightLog:
    header: Header
    ticks: list[TickRecord] = field(default_factory=list)
    truth: list[TruthRecord] = field(default_factory=list)


def _v(values: npt.ArrayLike) -> Any:
    """Rounded to the millimetre; None unless every value is finite (telemetry not yet in)."""
    array = np.asarray(values, dtype=np.float64)
    return tuple(round(float(v), 3) for v in array) if np.all(np.isfinite(array)) else None


def tick_record(
    t: float,
    state: str,
    position: npt.ArrayLike,
    velocity: npt.ArrayLike,
    sent: Setpoint | None,
    tick: Tick | None,
    grid: RollingGrid,
    tracks: Sequence[TrackEstimate],
    tick_ms: float,
) -> TickRecord:
    """The record of one control tick (positions to the millimetre)."""
    decision = tick.decision if tick is not None else None
    return TickRecord(
        t=round(t, 4),
        state=state,
        position=_v(position),
        velocity=_v(velocity),
        setpoint=SetpointRecord(
            position=_v(sent.position), velocity=_v(sent.velocity), yaw=round(sent.yaw, 4)
        )
        if sent is not None
        else None,
        local_goal=_v(decision.local_goal) if decision and decision.local_goal else None,
        reasons=tick.reasons if tick is not None else (),
        virtual=tuple(_v(grid.to_world(c)) for c in decision.virtual) if decision else (),
        tracks=tuple(_v((*k.position_m, max(k.size_m))) for k in tracks if k.confirmed),
        tick_ms=round(tick_ms, 3),
        reached=bool(decision and decision.reached),
    )


class FlightLogError(ValueError):
    """A file that is not a flight log; the message names the line and what is wrong."""


class FlightLogWriter:
    """Keeps records as they come, from any thread, and appends them to ``path`` if given:
    ``with FlightLogWriter(header, path) as w:``; ``w.log`` is the flight so far."""

    def __init__(self, header: Header, path: Path | None = None) -> None:
        self.log = FlightLog(header)
        self._lock = threading.Lock()
        self._file: IO[str] | None = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = path.open("w", encoding="utf-8")
        self._write(header)

    def _write(self, record: Record) -> None:
        if self._file is None:
            return
        line = record.model_dump_json() + "\n"
        with self._lock:
            self._file.write(line)

    def tick(self, record: TickRecord) -> None:
        self.log.ticks.append(record)
        self._write(record)

    def truth(self, record: TruthRecord) -> None:
        self.log.truth.append(record)
        self._write(record)

    def close(self) -> None:
        with self._lock:
            if self._file is not None:
                self._file.close()

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _lines(path: Path) -> Iterator[tuple[int, str]]:
    try:
        with path.open(encoding="utf-8") as f:
            yield from ((n, line) for n, line in enumerate(f, 1) if line.strip())
    except (OSError, UnicodeDecodeError) as exc:
        raise FlightLogError(f"{path}: cannot read: {exc}") from None


def read(path: Path) -> FlightLog:
    """Read and check a flight log; raise :class:`FlightLogError` naming the first bad line."""
    log: FlightLog | None = None
    for number, line in _lines(path):
        try:
            if log is None:
                log = FlightLog(Header.model_validate_json(line))
                continue
            record = BODY.validate_json(line)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"]) or "(line)"
            raise FlightLogError(
                f"{path}:{number}: {where}: {first['msg']} (is this a {FORMAT} file?)"
            ) from None
        if isinstance(record, TickRecord):
            log.ticks.append(record)
        else:
            log.truth.append(record)
    if log is None:
        raise FlightLogError(f"{path}: empty (a {FORMAT} file starts with its header line)")
    log.ticks.sort(key=lambda r: r.t)
    log.truth.sort(key=lambda r: r.t)
    return log
