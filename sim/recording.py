"""Flight-log records the simulator writes: the header of a scenario's flight, and the truth."""

from __future__ import annotations

import datetime
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import TypeAdapter

from companion.core.record import Header, TruthRecord, millimetre_rows
from sim.scenario import Scenario, with_absolute_map
from sim.vehicle import State
from sim.world import World


def header_for(
    scenario: Scenario,
    base: Path,
    mode: Literal["realtime", "lockstep"],
    resolution_m: float,
    timing: str | None = None,
) -> Header:
    """``base`` is the folder the scenario's map path is relative to; ``timing``, lockstep's
    timing profile."""
    return Header(
        mode=mode,
        timing=timing,
        created=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        resolution_m=resolution_m,
        scenario=with_absolute_map(scenario, base).model_dump(mode="json"),
    )


TRUTHS = TypeAdapter(list[TruthRecord])
"""Truth records made by the batch and validated in pydantic's core: 1.5 us a record, where
``model_construct``, unvalidated but in Python, took 4.5 (a record per physics step)."""


def truth_record(t: float, state: State, world: World) -> TruthRecord:
    return truth_records([(t, state)], world)[0]


def truth_records(steps: Sequence[tuple[float, State]], world: World) -> list[TruthRecord]:
    """The truth at each ``(t, state)``, the clearances in one vectorised call, each step at
    its own time (a call a step was a fifth of a crossing's flight), and the positions, speeds
    and clearances rounded to the millimetre in one kernel call (``millimetre_rows``: the
    numbers ``round`` gives, at a third of its time over 250 calls): a truth record per
    physics step (100 a second)."""
    positions = np.array([s.position for _, s in steps], dtype=np.float64).reshape(-1, 3)
    velocities = np.array([s.velocity for _, s in steps], dtype=np.float64).reshape(-1, 3)
    speeds = np.hypot(velocities[:, 0], velocities[:, 1])
    times = np.array([t for t, _ in steps], dtype=np.float64)
    clearances = world.clearances(positions[:, :2], times)
    rows = millimetre_rows(np.column_stack((positions, speeds, clearances)))
    return TRUTHS.validate_python(
        [
            {
                "t": round(t, 4),
                "position": (n, e, d),
                "speed_mps": speed,
                "clearance_m": c if math.isfinite(c) else None,
            }
            for (t, _), (n, e, d, speed, c) in zip(steps, rows, strict=True)
        ]
    )
