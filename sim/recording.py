"""Flight-log records the simulator writes: the header of a scenario's flight, and the truth."""

from __future__ import annotations

import datetime
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from companion.core.record import Header, TruthRecord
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


def _rounded(position: npt.NDArray[np.float64]) -> tuple[float, float, float]:
    n, e, d = (round(float(v), 3) for v in position)
    return (n, e, d)


def truth_record(t: float, state: State, world: World) -> TruthRecord:
    return truth_records([(t, state)], world)[0]


def truth_records(steps: Sequence[tuple[float, State]], world: World) -> list[TruthRecord]:
    """The truth at each ``(t, state)``; in a world where nothing moves, the clearances in one
    vectorised call."""
    points = np.array([s.position[:2] for _, s in steps], dtype=np.float64).reshape(-1, 2)
    if world.moving:
        clearances = [
            world.clearance((p[0], p[1]), t) for p, (t, _) in zip(points, steps, strict=True)
        ]
    else:
        clearances = list(world.clearances(points, 0.0))
    return [
        TruthRecord.model_construct(
            t=round(t, 4),
            position=_rounded(state.position),
            speed_mps=round(float(np.hypot(*state.velocity[:2])), 3),
            clearance_m=round(float(c), 3),
        )
        for (t, state), c in zip(steps, clearances, strict=True)
    ]
