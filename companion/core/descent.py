"""The paper's potential-field planner: descend ``P``, escaping local minima with virtual obstacles.

From the paper's pseudo-code: go to the neighbouring cell with the lowest potential; when the
vehicle is trapped (no neighbour lower than its cell) or would revisit a cell, treat the trapping
cell as occupied (a virtual obstacle), update the potential, and carry on; the flag clears once it
has fled, which here is simply the next strictly descending step.

Two guarantees the paper leaves implicit:
- A virtual obstacle never cuts the vehicle off from the goal. A cell whose free neighbours stay
  connected around it is blocked at once (a local test); otherwise floods from its neighbours
  (``grid.goal_side``) find which side still leads there, and the vehicle leaves that way.
- It terminates. Between escapes every move strictly lowers ``P``; each escape removes a free cell.
  So with budgets as large as the free space, the goal is always reached when it is reachable.

The descent runs compiled (``compiled.py``): a step reads nine cells, which Python did in
microseconds and machine code does in nanoseconds.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from pydantic import Field

from companion.core.compiled import compiled, doubled, inlined
from companion.core.grid import (
    STEPS,
    BoolGrid,
    Cell,
    Grid,
    cells_of,
    connected,
    goal_side_of,
    legal_move,
)
from companion.core.planning import PlanResult, check_endpoints
from companion.core.potential import FieldConfig, PotentialField, potential_at, raise_field
from companion.core.section import Section

Int64Array = npt.NDArray[np.int64]


class DescentConfig(Section):
    """Bounds on the descent with virtual-obstacle escapes."""

    max_steps: int = Field(200_000, gt=0, description="moves before the descent gives up [steps]")
    max_virtual_obstacles: int = Field(
        50_000, ge=0, description="virtual obstacles placed before the descent gives up [cells]"
    )


class PlannerConfig(Section):
    """The potential field and its descent: what the navigator (and ``companion plan``) use."""

    field: FieldConfig = FieldConfig()
    descent: DescentConfig = DescentConfig()


NAME = "apf"

RING = np.array([(-1, -1), (0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0)])
"""The 8 neighbours ``(dx, dy)`` in cyclic order: consecutive entries are 4-adjacent."""
REACHED, OUT_OF_STEPS, OUT_OF_VIRTUAL = 0, 1, 2
"""How the compiled descent ended."""


@compiled("boolean(boolean[:, ::1], int64, int64)")
def keeps_neighbours_connected(occupied: BoolGrid, x: int, y: int) -> bool:
    """True if cell ``(x, y)``'s free neighbours stay connected to each other without it.

    Then blocking the cell disconnects nothing anywhere (every path through it can go round).
    A corner neighbour that touches the cell only diagonally across two blocked cells is not a
    neighbour at all (no corner cutting) and is ignored.
    """
    height, width = occupied.shape
    free = np.zeros(8, dtype=np.bool_)
    for i in range(8):
        nx, ny = x + RING[i, 0], y + RING[i, 1]
        free[i] = 0 <= nx < width and 0 <= ny < height and not occupied[ny, nx]
    for i in range(0, 8, 2):  # corners sit at even indices
        if not free[i - 1] and not free[(i + 1) % 8]:
            free[i] = False
    runs = 0
    for i in range(8):
        if free[i] and not free[i - 1]:
            runs += 1
    return runs == 1 or (runs == 0 and bool(free.all()))


@inlined
def _p(
    distance: npt.NDArray[np.float32], x: int, y: int, ends: Int64Array, p_max: float, gain: float
) -> float:
    """``P`` at cell ``(x, y)``, from its distance to the nearest obstacle and to the goal."""
    return potential_at(distance[y, x], x - ends[2], y - ends[3], p_max, gain)


@inlined
def _lowest(
    distance: npt.NDArray[np.float32],
    options: Int64Array,
    n: int,
    ends: Int64Array,
    p_max: float,
    gain: float,
) -> tuple[int, float]:
    """The first of the ``n`` options with the lowest potential, and that potential."""
    best, lowest = 0, _p(distance, options[0, 0], options[0, 1], ends, p_max, gain)
    for i in range(1, n):
        here = _p(distance, options[i, 0], options[i, 1], ends, p_max, gain)
        if here < lowest:
            best, lowest = i, here
    return best, lowest


def plan(
    grid: Grid,
    start: Cell,
    goal: Cell,
    config: PlannerConfig | None = None,
) -> PlanResult:
    """Descend the potential field from ``start`` to ``goal`` on ``grid``."""
    config = config or PlannerConfig()
    descent = config.descent
    check_endpoints(grid, start, goal)
    if not connected(grid.blocked, start, goal):
        return PlanResult(
            NAME,
            False,
            (start,),
            "unreachable",
            "no path joins start and goal (checked before descending)",
        )
    occupied = grid.blocked.copy()  # C order, whatever the layout of blocked
    field = PotentialField.build(occupied, goal, config.field)
    c = config.field
    path, virtual, ended, updated, floods = _descend(
        occupied,
        field.distance,
        np.array([*start, *goal], dtype=np.int64),
        np.array([descent.max_steps, descent.max_virtual_obstacles], dtype=np.int64),
        c.p_max,
        c.attraction_gain,
    )
    cells, placed = cells_of(path), cells_of(virtual)
    if ended == REACHED:
        stats = {"field_updates": int(updated), "pocket_floods": int(floods)}
        return PlanResult(NAME, True, cells, virtual_obstacles=placed, stats=stats, field=field)
    why = (
        f"{descent.max_steps} steps taken"
        if ended == OUT_OF_STEPS
        else f"{len(placed)} virtual obstacles placed"
    )
    return PlanResult(
        NAME,
        False,
        cells,
        "budget_exhausted",
        f"descent budget exhausted: {why} (raise [descent] limits in the config)",
        placed,
        {"field_updates": int(updated)},
        field,
    )


@compiled(
    "Tuple((int64[:, ::1], int64[:, ::1], int64, int64, int64))"
    "(boolean[:, ::1], float32[:, ::1], int64[::1], int64[::1], float64, float64)"
)
def _descend(
    occupied: BoolGrid,
    distance: npt.NDArray[np.float32],
    ends: Int64Array,
    budgets: Int64Array,
    p_max: float,
    gain: float,
) -> tuple[Int64Array, Int64Array, int, int, int]:
    """The paper's descent on ``P`` of ``distance`` (lowered in place by each virtual obstacle).

    ``ends`` is start then goal ``(x, y, x, y)``, ``budgets`` steps then virtual obstacles.
    Returns the path, the virtual obstacles, how it ended, the field's updated cells and how many
    escapes needed floods to find the goal's side.
    """
    height, width = occupied.shape
    x, y, goal_x, goal_y = ends[0], ends[1], ends[2], ends[3]
    max_steps, max_virtual = budgets[0], budgets[1]
    visited = np.zeros((height, width), dtype=np.bool_)
    path = np.empty((1024, 2), dtype=np.int64)
    virtual = np.empty((64, 2), dtype=np.int64)
    options = np.empty((9, 2), dtype=np.int64)  # the legal moves (and the goal, for a flood)
    steps, placed, updated, floods = 0, 0, 0, 0
    path[0, 0], path[0, 1] = x, y
    visited[y, x] = True
    ended = REACHED
    while x != goal_x or y != goal_y:
        if steps >= max_steps:
            ended = OUT_OF_STEPS
            break
        n = 0  # in MOVES' order: ties go to the first
        for k in range(8):
            if legal_move(occupied, x, y, STEPS[k, 0], STEPS[k, 1]):
                options[n, 0], options[n, 1] = x + STEPS[k, 0], y + STEPS[k, 1]
                n += 1
        best, lowest = _lowest(distance, options, n, ends, p_max, gain)
        bx, by = options[best, 0], options[best, 1]
        if lowest >= _p(distance, x, y, ends, p_max, gain) or visited[by, bx]:
            if placed >= max_virtual:
                ended = OUT_OF_VIRTUAL
                break
            if not keeps_neighbours_connected(occupied, x, y):
                floods += 1
                occupied[y, x] = True
                options[n, 0], options[n, 1] = goal_x, goal_y
                goal_side = goal_side_of(occupied, options[: n + 1])
                kept = 0
                for i in range(n):
                    if goal_side[i]:
                        options[kept, 0], options[kept, 1] = options[i, 0], options[i, 1]
                        kept += 1
                n = kept
            occupied[y, x] = True
            if placed == virtual.shape[0]:
                virtual = doubled(virtual)
            virtual[placed, 0], virtual[placed, 1] = x, y
            placed += 1
            updated += raise_field(distance, x, y)
            best, _ = _lowest(distance, options, n, ends, p_max, gain)
            bx, by = options[best, 0], options[best, 1]
        x, y = bx, by
        steps += 1
        if steps == path.shape[0]:
            path = doubled(path)
        path[steps, 0], path[steps, 1] = x, y
        visited[y, x] = True
    return path[: steps + 1], virtual[:placed], ended, updated, floods
