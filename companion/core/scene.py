"""What the companion saw and planned in one tick, for a person: the live view and the log draw it.

References to the tick's own arrays, not copies: the core makes a new occupancy and field every
tick, so a scene stays true after the window rolls on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from companion.core.planning import ScalarField
from companion.core.types import Setpoint, Tracks


@dataclass(frozen=True)
class Window:
    """The rolling grid as it was: array ``[y, x]`` is world cell ``(origin_x + x, origin_y + y)``,
    ``x`` east and ``y`` north (``companion/core/rolling_grid.py``)."""

    origin: tuple[int, int]
    resolution_m: float
    occupancy: npt.NDArray[np.bool_]
    potential: ScalarField | None
    virtual: npt.NDArray[np.bool_]
    """The remembered virtual obstacles."""

    def corner_m(self) -> tuple[float, float]:
        """``(north, east)`` of the window's south-west corner."""
        return (self.origin[1] * self.resolution_m, self.origin[0] * self.resolution_m)


@dataclass(frozen=True)
class Scene:
    t: float
    """The core's clock [s]."""
    state: str
    position: tuple[float, float, float] | None
    """NED [m]; None before the autopilot's first position."""
    yaw: float
    radius_m: float
    setpoint: Setpoint | None
    goal: tuple[float, float] | None
    local_goal: tuple[float, float] | None
    path: tuple[tuple[float, float], ...]
    """The planned cells' centres, [north, east]."""
    carrot: tuple[float, float] | None
    """The point on the path the vehicle heads for."""
    tracks: Tracks
    reasons: tuple[str, ...]
    window: Window | None
    """None when the companion is not planning (before take-off, holding)."""
