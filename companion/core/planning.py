"""The planner interface: what every planner takes and returns, so they compare field by field."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from companion.core.grid import Cell, Grid, path_length
from companion.errors import PlanningInputError

FailureReason = Literal["unreachable", "budget_exhausted", "no_path_found"]
"""Why a plan did not reach the goal: no path exists; the planner's work bound ran out; the
planner stopped without finding one (a heuristic such as the genetic algorithm)."""


class ScalarField(Protocol):
    """A field a planner descended, its values worked out when asked (a picture wants them, a
    plan does not: the descent reads a few hundred cells of a field of a million)."""

    @property
    def total(self) -> npt.NDArray[np.float64]:
        """The value at every cell, ``[y, x]``."""
        ...


@dataclass(frozen=True, eq=False)
class Values:
    """A :class:`ScalarField` already worked out (dynamic programming's cost to go)."""

    total: npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A plan: the cells visited from start to wherever the planner stopped."""

    planner: str
    reached: bool
    path: tuple[Cell, ...]
    reason: FailureReason | None = None
    detail: str | None = None
    """A sentence on why the plan failed, for a person."""
    virtual_obstacles: tuple[Cell, ...] = ()
    stats: Mapping[str, int | float] = field(default_factory=dict)
    """Planner-specific diagnostics (nodes expanded, field updates, ...)."""
    field: ScalarField | None = None
    """The scalar field the planner descended, if it has one."""

    @property
    def length(self) -> float:
        return path_length(self.path)

    @property
    def steps(self) -> int:
        return len(self.path) - 1


def check_endpoints(grid: Grid, start: Cell, goal: Cell) -> None:
    """Raise :class:`PlanningInputError` unless start and goal are free cells of ``grid``."""
    for name, cell in (("start", start), ("goal", goal)):
        if not grid.contains(cell):
            raise PlanningInputError(
                f"{name} {cell[0]},{cell[1]} is outside the {grid.width} x {grid.height} grid "
                f"(x is the column 0..{grid.width - 1}, y the row 0..{grid.height - 1})"
            )
        if not grid.is_free(cell):
            raise PlanningInputError(f"{name} {cell[0]},{cell[1]} is on a blocked cell")
