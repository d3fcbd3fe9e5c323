"""The flight log's records: what the companion knew and did each tick, and, in simulation, the
truth.

A log is a :class:`Header`, then a :class:`TickRecord` for every control tick and, in simulation,
a :class:`TruthRecord` for every physics step (where the vehicle really was). Times are seconds
since the world's clock started. ``docs/flight-log.md`` is the contract; the file itself is
``companion/shell/flight_log.py``'s.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Annotated, Any, Literal, TypeVar

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from companion.core.compiled import compiled
from companion.core.pipeline import Tick
from companion.core.rolling_grid import RollingGrid
from companion.core.types import Setpoint, Tracks

FORMAT: Literal["companion.flightlog/1"] = "companion.flightlog/1"
Vector2 = tuple[float, float]
Vector3 = tuple[float, float, float]


class Record(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Header(Record):
    kind: Literal["header"] = "header"
    format: Literal["companion.flightlog/1"] = FORMAT
    mode: Literal["realtime", "lockstep", "service"]
    """``service``: ``companion run`` flying a real vehicle (no scenario, no truth)."""
    timing: str | None = Field(None, description="lockstep's timing profile (sim/timing.py)")
    created: str = Field(description="ISO 8601, UTC")
    resolution_m: float = Field(gt=0, description="the planning grid's cell size")
    scenario: dict[str, Any] | None = Field(
        None, description="the scenario flown, its map path absolute; null for a real flight"
    )
    vehicle: str | None = Field(None, description="the vehicle's id, for a real flight")


class SetpointRecord(Record):
    position: Vector3
    velocity: Vector3
    yaw: float


class TickRecord(Record):
    kind: Literal["tick"] = "tick"
    t: float
    state: str = Field(description="the mission state (companion/mission.py Mode)")
    why: str = Field("", description="the reason for the last change of mission state")
    flight_mode: str | None = Field(
        None, description="the autopilot's flight mode as the companion last heard it"
    )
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
    clearance_m: float | None = Field(
        description="to the nearest true obstacle surface (negative inside); null in a world "
        "with no obstacle"
    )  # not infinity: JSON has none, and the log was written and could not be read back


R = TypeVar("R", bound=Record)
_set = object.__setattr__  # a frozen model's attributes, as pydantic sets them


def constructed(model: type[R], values: dict[str, Any]) -> R:
    """``model.model_construct(**values)``, for ``values`` that give every field without a
    default: the same instance, its fields in the model's order (a test holds it so), without
    pydantic's walk over the fields for their aliases and defaults in Python (the record's
    stage of a lockstep tick 56 -> 43 us). Unvalidated: for the core's own values, checked
    already."""
    fields = {name: values.get(name, d) for name, d in _FIELDS[model]}
    return _built(model, fields, set(values))


def _built(model: type[R], fields: dict[str, Any], given: set[str]) -> R:
    """An instance of ``model`` holding ``fields``, as pydantic's own construction leaves one."""
    record = model.__new__(model)
    _set(record, "__dict__", fields)
    _set(record, "__pydantic_fields_set__", given)
    _set(record, "__pydantic_extra__", None)
    _set(record, "__pydantic_private__", None)
    return record


_FIELDS: dict[type[Record], tuple[tuple[str, Any], ...]] = {
    model: tuple((name, field.default) for name, field in model.model_fields.items())
    for model in (SetpointRecord, TickRecord)
}
"""Each model's fields in order, with their defaults (pydantic's marker for none)."""


def timed(record: TickRecord, tick_ms: float) -> TickRecord:
    """``record`` with the tick's compute time the shell measured, as ``model_copy`` makes it,
    without its walk over the model in Python for one field."""
    fields = {**record.__dict__, "tick_ms": round(tick_ms, 3)}
    return _built(TickRecord, fields, record.__pydantic_fields_set__ | {"tick_ms"})


BODY: TypeAdapter[TickRecord | TruthRecord] = TypeAdapter(
    Annotated[TickRecord | TruthRecord, Field(discriminator="kind")]
)


def millimetres(values: Iterable[float]) -> Any:
    """Rounded to the millimetre; None unless every value is finite (telemetry not yet in).
    A few values each time, so plain floats: numpy's conversions would cost more than this."""
    floats = values.tolist() if isinstance(values, np.ndarray) else values
    rounded = tuple([round(v, 3) for v in floats])
    return rounded if all(map(math.isfinite, rounded)) else None


def millimetre_rows(v: npt.NDArray[np.float64]) -> Any:
    """The rows of ``v`` rounded to the millimetre, every value as :func:`millimetres` rounds
    it (a tick's tracks, fifty of them: 4 % of lockstep in Python, then a dozen numpy calls):
    ``rint(v * 1000) / 1000`` is the float nearest the decimal ``round(v, 3)`` makes, unless
    ``v * 1000`` lay within its own rounding error of a half, where ``round`` decides."""
    rounded, doubtful = _rint_millimetres(np.ascontiguousarray(v, dtype=np.float64))
    out: list[list[float]] = rounded.tolist()
    columns = v.shape[1]
    for k in doubtful.tolist():
        out[k // columns][k % columns] = round(float(v.flat[k]), 3)
    return list(map(tuple, out))


@compiled("Tuple((float64[:, ::1], int64[::1]))(float64[:, ::1])")
def _rint_millimetres(
    v: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """``rint(v * 1000) / 1000``, and the flat indices where that may not be ``round``'s:
    within 8 x the product's rounding error of a half, past ``rint``'s reach (1e9), or not
    finite."""
    rounded = np.empty_like(v)
    doubtful = np.empty(v.size, dtype=np.int64)
    count = 0
    for i in range(v.shape[0]):
        for j in range(v.shape[1]):
            scaled = v[i, j] * 1000.0
            whole = np.rint(scaled)
            rounded[i, j] = whole / 1000.0
            if not (abs(v[i, j]) < 1e9) or abs(scaled - whole) > 0.5 - abs(scaled) * 2.0**-50:
                doubtful[count] = i * v.shape[1] + j
                count += 1
    return rounded, doubtful[:count]


@compiled("float64[:, ::1](float64[:, :], float64[:, :], boolean[:])")
def _confirmed_rows(
    position: npt.NDArray[np.float64],
    size: npt.NDArray[np.float64],
    confirmed: npt.NDArray[np.bool_],
) -> npt.NDArray[np.float64]:
    """North, east and the larger extent of each confirmed track: what a tick's record keeps
    of its tracks (numpy's stack, max and mask were four calls' dispatch, every tick)."""
    rows = np.empty((np.count_nonzero(confirmed), 3))
    k = 0
    for i in range(len(confirmed)):
        if confirmed[i]:
            rows[k, 0], rows[k, 1] = position[i, 0], position[i, 1]
            rows[k, 2] = max(size[i, 0], size[i, 1])
            k += 1
    return rows


def tick_record(
    t: float,
    state: str,
    why: str,
    flight_mode: str | None,
    position: Iterable[float],
    velocity: Iterable[float],
    sent: Setpoint | None,
    tick: Tick | None,
    grid: RollingGrid,
    tracks: Tracks,
    tick_ms: float,
) -> TickRecord:
    """The record of one control tick (positions to the millimetre). Built from the core's own
    values, checked already, so not validated again (:func:`constructed`: a tick's budget)."""
    decision = tick.decision if tick is not None else None
    setpoint = None
    if sent is not None:
        setpoint = constructed(
            SetpointRecord,
            {
                "position": millimetres(sent.position),
                "velocity": millimetres(sent.velocity),
                "yaw": round(sent.yaw, 4),
            },
        )
    virtual = tuple(millimetres(grid.to_world(c)) for c in decision.virtual) if decision else ()
    return constructed(
        TickRecord,
        {
            "t": round(t, 4),
            "state": state,
            "why": why,
            "flight_mode": flight_mode,
            "position": millimetres(position),
            "velocity": millimetres(velocity),
            "setpoint": setpoint,
            "local_goal": millimetres(decision.local_goal)
            if decision and decision.local_goal
            else None,
            "reasons": tick.reasons if tick is not None else (),
            "virtual": virtual,
            "tracks": tuple(
                millimetre_rows(_confirmed_rows(tracks.position, tracks.size, tracks.confirmed))
            )
            if len(tracks)
            else (),  # a map's flight has none: two kernels' calls for nothing, every tick
            "tick_ms": round(tick_ms, 3),
            "reached": bool(decision and decision.reached),
        },
    )
