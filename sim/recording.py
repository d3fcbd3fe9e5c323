"""Flight-log records the simulator writes: the header of a scenario's flight, and the truth."""

from __future__ import annotations

import datetime
from pathlib import Path
from typing import Literal

import numpy as np

from companion.core.record import Header, TruthRecord
from sim.scenario import Scenario, with_absolute_map
from sim.vehicle import State
from sim.world import World


def header_for(
    scenario: Scenario, base: Path, mode: Literal["realtime", "lockstep"], resolution_m: float
) -> Header:
    """``base`` is the folder the scenario's map path is relative to."""
    return Header(
        mode=mode,
        created=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        resolution_m=resolution_m,
        scenario=with_absolute_map(scenario, base).model_dump(mode="json"),
    )


def truth_record(t: float, state: State, world: World) -> TruthRecord:
    n, e, d = (float(v) for v in state.position)
    return TruthRecord(
        t=round(t, 4),
        position=(round(n, 3), round(e, 3), round(d, 3)),
        speed_mps=round(float(np.hypot(*state.velocity[:2])), 3),
        clearance_m=round(world.clearance((n, e), t), 3),
    )
