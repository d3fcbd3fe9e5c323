"""The flight log's records: numpy's rounding, checked against Python's round value for value
(the core's tick records and the simulator's truth), and the tick records' construction against
pydantic's own."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import BaseModel

from companion.core.record import (
    SetpointRecord,
    TickRecord,
    constructed,
    millimetre_rows,
    timed,
)
from sim.recording import truth_records
from sim.vehicle import State
from sim.world import Cylinder, World

pytestmark = pytest.mark.own_clock

finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e7, max_value=1e7)
# a millimetre's half and the floats either side of it: where rint(v * 1000) can go wrong
halves = st.builds(
    lambda k, step: (
        float(np.nextafter((k + 0.5) / 1000, math.inf * step)) if step else (k + 0.5) / 1000
    ),
    st.integers(-(10**9), 10**9),
    st.sampled_from([-1, 0, 1]),
)


@given(st.lists(st.tuples(finite | halves, finite | halves, finite | halves), max_size=30))
def test_millimetre_rows_round_every_value_as_python_does(rows: list[tuple[float, ...]]) -> None:
    got = millimetre_rows(np.array(rows, dtype=np.float64).reshape(-1, 3))
    want = [tuple(round(v, 3) for v in row) for row in rows]
    assert got == want
    assert [tuple(math.copysign(1, v) for v in r) for r in got] == [
        tuple(math.copysign(1, v) for v in r) for r in want
    ]  # -0.0 stays -0.0, as JSON writes it


def test_a_row_past_numpys_reach_is_rounded_by_python() -> None:
    rows = [(0.0625, 1.0, -2.5)] * 20 + [(2.0**60 + 2.0**8, math.inf, -math.inf)]
    assert millimetre_rows(np.array(rows)) == [tuple(round(v, 3) for v in row) for row in rows]


@pytest.mark.parametrize("shapes", [(), (Cylinder((3.0, -2.0), 1.5, (0.5, 0.0)),)])
def test_truth_records_round_every_field_as_python_does(shapes: tuple[Cylinder, ...]) -> None:
    """The truth's positions, speeds and clearances, rounded in one kernel call, are the
    numbers ``round`` gives each of them; a world with no obstacle has no clearance."""
    world, rng = World(shapes), np.random.default_rng(7)
    steps = [(0.01 * k, State(rng.normal(0, 20, 3), rng.normal(0, 3, 3), 0.5)) for k in range(60)]
    records = truth_records(steps, world)
    clearances = world.clearances(
        np.array([s.position[:2] for _, s in steps]), 0.01 * np.arange(60)
    )
    for record, (t, state), clearance in zip(records, steps, clearances.tolist(), strict=True):
        assert record.t == round(t, 4)
        assert record.position == tuple(round(v, 3) for v in state.position.tolist())
        assert record.speed_mps == round(float(np.hypot(*state.velocity[:2])), 3)
        assert record.clearance_m == (round(clearance, 3) if shapes else None)


TICK = {
    "t": 12.5,
    "state": "navigating",
    "why": "",
    "flight_mode": "OFFBOARD",
    "position": (1.0, -2.0, -3.0),
    "velocity": (0.5, 0.0, 0.0),
    "local_goal": (4.0, 5.0),
    "reasons": ("route", "escape"),
    "virtual": ((1.5, 2.5),),
    "tracks": ((3.0, 4.0, 1.2),),
    "tick_ms": 0.0,
    "reached": False,
}


def same_instance(got: BaseModel | None, want: BaseModel) -> None:
    """Equal as pydantic compares them, and in everything it keeps beside the fields."""
    assert got == want
    assert type(got) is type(want)
    for attribute in (
        "__dict__",
        "__pydantic_fields_set__",
        "__pydantic_extra__",
        "__pydantic_private__",
    ):
        assert getattr(got, attribute) == getattr(want, attribute), attribute
    assert list(got.__dict__) == list(want.__dict__)  # the fields' order, as the JSON has it
    assert got.model_dump_json() == want.model_dump_json()


@pytest.mark.parametrize(
    "setpoint", [None, {"position": (1.0, 2.0, -3.0), "velocity": (0.0, 0.5, 0.0), "yaw": 0.25}]
)
def test_a_constructed_tick_record_is_the_one_model_construct_makes(
    setpoint: dict[str, object] | None,
) -> None:
    sent = None if setpoint is None else constructed(SetpointRecord, setpoint)
    if setpoint is not None:
        same_instance(sent, SetpointRecord.model_construct(**setpoint))
    values = {**TICK, "setpoint": sent}
    same_instance(constructed(TickRecord, values), TickRecord.model_construct(**values))


def test_a_timed_record_is_the_one_model_copy_makes() -> None:
    record = constructed(TickRecord, {**TICK, "setpoint": None})
    want = record.model_copy(update={"tick_ms": 1.234})
    same_instance(timed(record, 1.2344), want)
    assert record.tick_ms == 0.0  # the core's record is left as it was
