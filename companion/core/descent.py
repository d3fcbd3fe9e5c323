"""The paper's potential-field planner: descend ``P``, escaping local minima with virtual obstacles.

From the paper's pseudo-code: go to the neighbouring cell with the lowest potential; when the
vehicle is trapped (no neighbour lower than its cell) or would revisit a cell, treat the trapping
cell as occupied (a virtual obstacle), update the potential, and carry on; the flag clears once it
has fled, which here is simply the next strictly descending step.

Two guarantees the paper leaves implicit:
- A virtual obstacle never cuts the vehicle off from the goal. A cell whose free neighbours stay
  connected around it is blocked at once (a local test); otherwise the free space is relabelled and
  the vehicle may only leave towards the goal's side.
- It terminates. Between escapes every move strictly lowers ``P``; each escape removes a free cell.
  So with budgets as large as the free space, the goal is always reached when it is reachable.
"""

from __future__ import annotations

from pydantic import Field

from companion.core.grid import BoolGrid, Cell, Grid, components
from companion.core.planning import PlanResult, check_endpoints
from companion.core.potential import FieldConfig, PotentialField
from companion.core.section import Section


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

_RING: tuple[tuple[int, int], ...] = (
    (-1, -1),
    (0, -1),
    (1, -1),
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
)
"""The 8 neighbours in cyclic order: consecutive entries are 4-adjacent."""


def keeps_neighbours_connected(occupied: BoolGrid, cell: Cell) -> bool:
    """True if ``cell``'s free neighbours stay connected to each other without ``cell``.

    Then blocking ``cell`` disconnects nothing anywhere (every path through it can go round).
    A corner neighbour that touches ``cell`` only diagonally across two blocked cells is not a
    neighbour at all (no corner cutting) and is ignored.
    """
    x, y = cell
    height, width = occupied.shape
    free = [
        0 <= x + dx < width and 0 <= y + dy < height and not occupied[y + dy, x + dx]
        for dx, dy in _RING
    ]
    for i in range(0, 8, 2):  # corners sit at even indices
        if not free[i - 1] and not free[i + 1]:
            free[i] = False
    runs = sum(1 for i in range(8) if free[i] and not free[i - 1])
    return runs == 1 or (runs == 0 and all(free))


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
    labels = components(grid.blocked)
    if labels[start[1], start[0]] != labels[goal[1], goal[0]]:
        return PlanResult(
            NAME,
            False,
            (start,),
            "unreachable",
            "no path joins start and goal (checked before descending)",
        )

    occupied = grid.blocked.copy()
    field = PotentialField.build(occupied, goal, config.field)
    potential = field.total
    path = [start]
    visited = {start}
    virtual: list[Cell] = []
    updated = relabels = 0
    cell = start
    while cell != goal:
        if len(path) > descent.max_steps:
            return _failed(path, virtual, field, f"{descent.max_steps} steps taken", updated)
        options = [n for n, _ in grid.neighbours(cell, occupied)]
        best = min(options, key=lambda n: potential[n[1], n[0]])
        if potential[best[1], best[0]] >= potential[cell[1], cell[0]] or best in visited:
            if len(virtual) >= descent.max_virtual_obstacles:
                return _failed(
                    path, virtual, field, f"{len(virtual)} virtual obstacles placed", updated
                )
            if not keeps_neighbours_connected(occupied, cell):
                relabels += 1
                occupied[cell[1], cell[0]] = True
                cut = components(occupied)
                goal_side = cut[goal[1], goal[0]]
                options = [n for n in options if cut[n[1], n[0]] == goal_side]
            occupied[cell[1], cell[0]] = True
            virtual.append(cell)
            updated += field.add_obstacle(cell)
            best = min(options, key=lambda n: potential[n[1], n[0]])
        cell = best
        path.append(cell)
        visited.add(cell)
    return PlanResult(
        NAME,
        True,
        tuple(path),
        virtual_obstacles=tuple(virtual),
        stats={"field_updates": updated, "relabels": relabels},
        field=potential,
    )


def _failed(
    path: list[Cell], virtual: list[Cell], field: PotentialField, why: str, updated: int
) -> PlanResult:
    return PlanResult(
        NAME,
        False,
        tuple(path),
        "budget_exhausted",
        f"descent budget exhausted: {why} (raise [descent] limits in the config)",
        tuple(virtual),
        {"field_updates": updated},
        field.total,
    )
