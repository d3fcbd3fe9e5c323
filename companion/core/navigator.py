"""Choosing where to go next on the rolling grid, and the setpoint that goes there.

Each tick, on the current occupancy of real obstacles (tracks, point evidence, the geofence:
never the virtual obstacles, which are the descent's memory and not the world):
1. The target is the mission goal's cell when it can be reached in the window; else the way
   out of the window with the least distance to it plus distance on to the goal (beyond the
   window is assumed free, as D* Lite does; within it, a detour longer than the look-ahead that
   the obstacles force on the way to a cell counts too): the window cell on the straight line
   to the goal when that can be reached; kept in the world for ``replan_s``, and keeping to
   one side of an obstacle wider than the window; only when the vehicle is shut in, the
   reachable cell nearest the goal.
2. If the straight line to the target is free, the local goal is on it, at most ``lookahead_m``
   away (``direct``). Otherwise the
   local goal is the point ``lookahead_m`` along an A* route to the target (``route``; searched
   on cells twice the size first, a quarter of the work, then on the fine cells), so the
   potential field never faces a trap larger than its escape budget. The route is kept and
   reused while its cells stay free and it still leads near the target, refreshed every
   ``replan_s``, and replaced by the fresh one only if that is shorter by a fifth: a gap that
   flickers open and shut with the tracks' noise must not flip the vehicle between two ways.
3. The paper's potential field is descended from the vehicle to the local goal, placing virtual
   obstacles where it is trapped (``escape``); they are remembered on the grid, and forgotten
   when, with the window moved on, they would cut the vehicle off from the local goal
   (``virtual_forgotten``). If the descent fails its budget the route itself is followed.
4. The setpoint heads for the carrot, the farthest point within ``carrot_m`` down that path still
   in a free straight line from the vehicle, at the cruise speed, slowed to
   stop where the plan ends (the goal, or the end of the reachable space); yaw faces the travel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from pydantic import Field
from scipy import ndimage

from companion.core import descent
from companion.core.compiled import compiled, inlined
from companion.core.descent import PlannerConfig
from companion.core.grid import Cell, Grid, cells_of, connected, open_travel, region, travel
from companion.core.planning import PlanResult, ScalarField
from companion.core.rolling_grid import BoolGrid, RollingGrid, centre
from companion.core.search import astar, search_kernel
from companion.core.section import Section
from companion.core.types import Setpoint


class NavigatorConfig(Section):
    """How the local goal and the setpoint are chosen."""

    cruise_speed_mps: float = Field(2.0, gt=0, le=30, description="speed along the path [m/s]")
    approach_accel_mps2: float = Field(
        1.0, gt=0, le=20, description="deceleration planned towards the goal [m/s^2]"
    )
    carrot_m: float = Field(1.5, gt=0, le=50, description="the setpoint heads this far down [m]")
    lookahead_m: float = Field(6.0, gt=0, le=200, description="local goal along the route [m]")
    replan_s: float = Field(5.0, gt=0, le=60, description="the route is refreshed every [s]")
    goal_tolerance_m: float = Field(0.5, gt=0, le=10, description="goal reached within [m]")


ROUTE_TARGET_SLACK_CELLS = 8
"""A route is reused while its target cell is within this many cells of the new one."""
ROUTE_SWITCH_GAIN = 0.8
"""A refreshed route replaces a still valid one only if it is this much shorter or less."""
NO_ROUTE = np.empty((0, 2), dtype=np.int64)


class Planned(NamedTuple):
    """The planned window cells, with the window's origin and resolution they are in."""

    cells: tuple[Cell, ...] = ()
    origin: tuple[int, int] = (0, 0)
    resolution: float = 1.0


NOT_PLANNED = Planned()


@dataclass(frozen=True)
class Decision:
    """What the navigator wants this tick, before the governor."""

    setpoint: Setpoint
    local_goal: tuple[float, float] | None
    reasons: tuple[str, ...]
    planned: Planned = NOT_PLANNED
    virtual: tuple[Cell, ...] = ()
    reached: bool = False
    potential: ScalarField | None = None
    """The field the descent went down, on the window (for a view: worked out when asked)."""
    carrot: tuple[float, float] | None = None
    """The point on the path the vehicle heads for, [north, east]."""

    @cached_property
    def path(self) -> tuple[tuple[float, float], ...]:
        """The planned cells' centres, [north, east], as :meth:`RollingGrid.to_world` finds
        them: worked out when asked (a scene, a neighbour), not on every tick."""
        cells, origin, resolution = self.planned
        return tuple(centre(cell, origin, resolution) for cell in cells)


@dataclass
class Navigator:
    config: NavigatorConfig
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    """The field and the descent's budgets (``[planner.field]``, ``[planner.descent]``)."""
    route: npt.NDArray[np.int64] = field(default_factory=lambda: NO_ROUTE)
    """World cells ``(i, j)`` of the A* route, a row each, when one is in use."""
    route_time: float = -math.inf
    route_target: tuple[int, int] | None = None
    exit: tuple[int, int] | None = None
    """World cell of the way out of the window, when the goal cannot be reached inside it."""
    exit_time: float = -math.inf
    exit_heading: tuple[float, float] | None = None
    """Unit direction, in cells, towards the way out first chosen, kept until the way opens."""
    last_descent: (
        tuple[tuple[PlannerConfig, tuple[int, ...], bytes, Cell, Cell], PlanResult] | None
    ) = None
    """The last descent's inputs (the planner's config, the blocked window's shape and bytes,
    its start and goal) and its plan."""

    def decide(
        self,
        grid: RollingGrid,
        occupancy: BoolGrid,
        position: npt.NDArray[np.float64],
        yaw: float,
        goal: tuple[float, float],
        altitude_m: float,
        now: float,
        dt: float,
    ) -> Decision:
        c = self.config
        north, east = float(position[0]), float(position[1])
        down = -altitude_m
        to_goal = math.hypot(goal[0] - north, goal[1] - east)
        if to_goal <= c.goal_tolerance_m:
            hold = Setpoint(np.array([goal[0], goal[1], down]), np.zeros(3), yaw)
            return Decision(hold, goal, ("goal_reached",), reached=True)
        reasons: list[str] = []
        start = grid.to_cell(north, east)
        if not grid.inside(start):
            return Decision(Setpoint.brake(position, yaw), None, ("outside_window",))
        if occupancy[start[1], start[0]]:
            start = nearest_free(occupancy, start)
            reasons.append("inside_inflation")
        target = self._target(grid, occupancy, start, goal, now)
        if target is None:
            return Decision(Setpoint.brake(position, yaw), None, ("no_free_cell",))
        if line_free(occupancy, start, target):
            local = toward(start, target, c.lookahead_m / grid.resolution)
            route = np.array([start, local], dtype=np.int64)
            reasons.append("direct")
            self.route = NO_ROUTE
        else:
            route = self._route(grid, occupancy, start, target, now)
            if not len(route):
                return Decision(Setpoint.brake(position, yaw), None, ("no_path",))
            local = along(route, c.lookahead_m / grid.resolution)
            reasons.append("route")
        result = self._descend(grid, occupancy, start, local, now, reasons)
        path = list(result.path) if result.reached else list(cells_of(route))
        if result.virtual_obstacles:
            reasons.append("escape")
        if not result.reached:
            reasons.append("descent_failed")
        at = (east / grid.resolution - grid.origin[0], north / grid.resolution - grid.origin[1])
        carrot = grid.to_world(visible_carrot(occupancy, path, c.carrot_m / grid.resolution, at))
        heading = (carrot[0] - north, carrot[1] - east)
        length = math.hypot(*heading)
        end = grid.to_world(path[-1])
        remaining = path_length_cells(path) * grid.resolution + math.hypot(
            end[0] - north, end[1] - east
        ) * (len(path) == 1)
        if path[-1] == target and target == grid.to_cell(*goal):
            remaining = min(remaining, to_goal)
        # Stop where the plan ends: at the goal, or where the reachable space runs out.
        speed = min(c.cruise_speed_mps, math.sqrt(2.0 * c.approach_accel_mps2 * remaining))
        if length < 1e-6:
            velocity = np.zeros(3)
        else:
            velocity = np.array([heading[0] / length * speed, heading[1] / length * speed, 0.0])
        travel_yaw = math.atan2(velocity[1], velocity[0]) if speed > 0.2 else yaw
        target_position = np.array([north + velocity[0] * dt, east + velocity[1] * dt, down])
        return Decision(
            Setpoint(target_position, velocity, travel_yaw),
            grid.to_world(local),
            tuple(reasons),
            Planned(tuple(path), grid.origin, grid.resolution),
            tuple(result.virtual_obstacles),
            potential=result.field,
            carrot=carrot,
        )

    def _descend(
        self,
        grid: RollingGrid,
        occupancy: BoolGrid,
        start: Cell,
        local: Cell,
        now: float,
        reasons: list[str],
    ) -> PlanResult:
        """The descent to the local goal, kept off the real obstacles and the remembered virtual
        ones, unless those cut the vehicle off from it (the descent checks that before it
        starts); then they are forgotten (``virtual_forgotten``) and it descends again: a memory
        that traps the vehicle is worse than none."""
        blocked = grid.with_virtual(occupancy, now)
        blocked[start[1], start[0]] = blocked[local[1], local[0]] = False
        result = self.planned(blocked, start, local)
        if result.reason != "unreachable" or not grid.any_virtual(now):
            return result
        grid.forget_virtual()
        reasons.append("virtual_forgotten")
        blocked = occupancy.copy()
        blocked[start[1], start[0]] = blocked[local[1], local[0]] = False
        return self.planned(blocked, start, local)

    def planned(self, blocked: BoolGrid, start: Cell, goal: Cell) -> PlanResult:
        """``descent.plan`` on ``blocked``, or the last descent's plan again when its window,
        start and goal were the same, cell for cell, with the same planner's config: the plan
        is a function of those alone, and a still map's window does not change between the
        vehicle's cell crossings (40 % of movingai-room's plans; the bytes' comparison is 1-2
        us, a descent 60-100)."""
        inputs = (self.planner, blocked.shape, blocked.tobytes(), start, goal)
        if self.last_descent is not None and self.last_descent[0] == inputs:
            return self.last_descent[1]
        result = descent.plan(Grid(blocked), start, goal, self.planner)
        self.last_descent = (inputs, result)
        return result

    def _target(
        self,
        grid: RollingGrid,
        occupancy: BoolGrid,
        start: Cell,
        goal: tuple[float, float],
        now: float,
    ) -> Cell | None:
        """Where to head in the window: the goal's cell when the vehicle can reach it there; else
        the best way out of the window (see :meth:`_exit`), which is the window cell on the
        straight line to the goal whenever that can be reached; else, shut in, the reachable
        cell nearest the goal."""
        if occupancy[start[1], start[0]]:
            return None
        cell = grid.to_cell(*goal)
        if grid.inside(cell) and joined(occupancy, start, cell):
            self.exit_heading = None  # the way is open: no side to keep to
            return cell
        way_out = self._exit(grid, occupancy, start, goal, now)
        if way_out is not None:
            return way_out
        ys, xs = np.nonzero(region(occupancy, start))
        gx, gy = cell
        best = int(np.argmin((xs - gx) ** 2 + (ys - gy) ** 2))
        return (int(xs[best]), int(ys[best]))

    def _exit(
        self,
        grid: RollingGrid,
        occupancy: BoolGrid,
        start: Cell,
        goal: tuple[float, float],
        now: float,
    ) -> Cell | None:
        """The reachable cell on the window's edge that minimises the distance to it plus the
        distance on to the goal: the way on if what lies beyond the window is free (the
        free-space assumption of D* Lite); the route there is the A* route's job. The distance
        to it is the straight line, plus the detour the obstacles force on the way when the
        cell so chosen is out of sight behind one longer than the look-ahead (``travel``). Never the
        vehicle's own cell (the edge is half a window away), so it cannot hover in a dead end
        nearest the goal. Kept (in world cells) while it stays reachable, fresh and farther than
        the lookahead; chosen again, it keeps to the side first chosen (an edge cell behind that
        heading only when none ahead is reachable), as a bug algorithm follows a wall one way:
        without that, going round a wall wider than the window flip-flopped between its ends."""
        ox, oy = grid.origin
        if self.exit is not None:
            x, y = self.exit[0] - ox, self.exit[1] - oy
            far = math.hypot(x - start[0], y - start[1]) * grid.resolution > self.config.lookahead_m
            fresh = now - self.exit_time < self.config.replan_s
            if fresh and far and grid.inside((x, y)) and joined(occupancy, start, (x, y)):
                return (x, y)
        reachable = region(occupancy, start)
        edge = np.zeros_like(reachable)
        edge[0, :] = edge[-1, :] = edge[:, 0] = edge[:, -1] = True
        ys, xs = np.nonzero(edge & reachable)
        if not len(xs):
            self.exit = None
            return None
        gx, gy = grid.to_cell(*goal)
        dx, dy = xs - start[0], ys - start[1]
        on = np.hypot(xs - gx, ys - gy)
        behind = np.zeros(len(xs))
        if self.exit_heading is not None:  # keep to the side chosen: turn back only if shut
            hx, hy = self.exit_heading
            behind = np.asarray((dx * hx + dy * hy < 0) * 4.0 * grid.cells, dtype=np.float64)
        by_line = np.hypot(dx, dy) + on + behind
        best = int(np.argmin(by_line))
        if not line_free(occupancy, start, (int(xs[best]), int(ys[best]))):
            # out of sight: the obstacles between force a detour on the way there. One longer
            # than the look-ahead is another way, not a step round a tree: then every exit is
            # costed with its detour (a cell seen across a wall looked nearer than the open one
            # beside the vehicle, and corridor-head-on's b1 turned back for it). The detour,
            # not the path's length: octile paths run up to 8 % longer than the line off the
            # eight directions, which would pull every choice onto them
            detour = travel(occupancy, start)[ys, xs] - open_travel(dx, dy)
            if detour[best] * grid.resolution > self.config.lookahead_m:
                best = int(np.argmin(by_line + detour))
        x, y = int(xs[best]), int(ys[best])
        self.exit, self.exit_time = (x + ox, y + oy), now
        length = math.hypot(x - start[0], y - start[1])
        # on the line to the goal (going round a tree on the way does not take it off that
        # line): nothing to go round, so no side to keep to
        straight = by_line[best] <= math.hypot(gx - start[0], gy - start[1]) + 2.0
        self.exit_heading = None if straight else ((x - start[0]) / length, (y - start[1]) / length)
        return (x, y)

    def _route(
        self, grid: RollingGrid, occupancy: BoolGrid, start: Cell, target: Cell, now: float
    ) -> npt.NDArray[np.int64]:
        """The A* route to ``target`` (window cells, a row each), reused while valid and fresh."""
        ox, oy = grid.origin
        world_target = (target[0] + ox, target[1] + oy)
        near = (
            self.route_target is not None
            and max(
                abs(world_target[0] - self.route_target[0]),
                abs(world_target[1] - self.route_target[1]),
            )
            <= ROUTE_TARGET_SLACK_CELLS
        )  # a far goal's target cell slides with the window
        fresh = now - self.route_time < self.config.replan_s
        kept = _ahead(self.route, ox, oy, occupancy, *start) if near else NO_ROUTE
        if len(kept) and fresh:  # still valid: from the vehicle on along it
            return kept
        path = coarse_route(occupancy, start, target) or fine_route(occupancy, start, target)
        found = np.array(path, dtype=np.int64).reshape(-1, 2)
        if len(kept) and path_length_cells(path) > ROUTE_SWITCH_GAIN * path_length_cells(
            cells_of(kept)
        ):
            found = kept  # not enough shorter to turn for: a flickering gap must not flip it
        self.route = found + np.array([ox, oy])
        self.route_time, self.route_target = now, world_target
        return found


def joined(occupancy: BoolGrid, a: Cell, b: Cell) -> bool:
    """Whether ``b`` is free and joined to free ``a`` (two floods that meet: in the open about
    a line's cells, where labelling the window visits all of it)."""
    return not occupancy[b[1], b[0]] and connected(occupancy, a, b)


def fine_route(occupancy: BoolGrid, start: Cell, target: Cell) -> list[Cell]:
    result = astar(Grid(occupancy), start, target)
    return list(result.path) if result.reached else []


def coarse_route(occupancy: BoolGrid, start: Cell, target: Cell) -> list[Cell]:
    """A* on cells twice the size, a quarter of the nodes; the route is then drawn back on the
    fine cells through a free cell of each coarse one, each step a straight line that must be
    free. A coarse cell is blocked only if all four of its cells are: pooled conservatively
    (blocked if any is), a gap narrower than two coarse cells closes or not with the window's
    alignment, and the route went round the wall instead, flipping as the vehicle moved. Here a
    gap too narrow for the lines fails the check, and the caller searches the fine grid; an
    inflated obstacle is several cells thick, so no wall is seen through. Empty when there is
    no such route."""
    h, w = occupancy.shape
    pooled = np.ones(((h + 1) // 2, (w + 1) // 2), dtype=np.bool_)
    for dy in (0, 1):
        for dx in (0, 1):
            part = occupancy[dy::2, dx::2]
            pooled[: part.shape[0], : part.shape[1]] &= part
    ends = np.array([start[0] // 2, start[1] // 2, target[0] // 2, target[1] // 2], np.int64)
    coarse, _, _ = search_kernel(pooled, ends, 1.0)  # A*; its ends free (their fine cells are)
    if not len(coarse):
        return []
    corners = _drawn_back(np.ascontiguousarray(occupancy), coarse, *start, *target)
    return list(cells_of(corners))


NEAREST_FREE_REACH_CELLS = 8
"""The first square searched around a cell for :func:`nearest_free`: about the inflation's
depth, where the vehicle is when it needs one."""


def nearest_free(occupancy: BoolGrid, cell: Cell) -> Cell:
    """The free cell nearest ``cell``: the Euclidean distance transform's feature transform
    over a square of ``reach`` cells around it, doubled until that holds a free cell no
    farther than ``reach`` (then every cell nearer lies inside the square, so the answer, ties
    included, is the whole window's). The whole window's transform took 2 ms at 160^2, every
    tick the vehicle was in the inflation; this takes 0.04 ms."""
    if occupancy.all():
        return cell
    x, y = cell
    reach = NEAREST_FREE_REACH_CELLS
    while True:
        x0, y0 = max(0, x - reach), max(0, y - reach)
        square = occupancy[y0 : y + reach + 1, x0 : x + reach + 1]
        if not square.all():
            distance, (iy, ix) = ndimage.distance_transform_edt(square, return_indices=True)
            if square.shape == occupancy.shape or distance[y - y0, x - x0] <= reach:
                return (int(ix[y - y0, x - x0]) + x0, int(iy[y - y0, x - x0]) + y0)
        reach *= 2


def line_free(occupancy: BoolGrid, a: Cell, b: Cell) -> bool:
    """True if every cell the segment from ``a`` to ``b`` passes (sampled at 1/3 cell) is free."""
    return _line_free(np.ascontiguousarray(occupancy), *a, *b)


def visible_carrot(
    occupancy: BoolGrid, path: list[Cell], cells: float, at: tuple[float, float]
) -> Cell:
    """The farthest cell of ``path`` within ``cells`` of travel that the vehicle, at ``at``
    (window cells, fractional: ``x`` east, ``y`` north), sees in a free straight line, so heading
    for it cuts no corner into the inflation and the governor's braking ray ahead is free (seen
    from the cell's centre instead, a vehicle off the centre beside a door headed into the
    inflation and was braked to zero for ever). When it sees none (it is inside the inflation),
    the plan's first step. A path's steps are a cell or more (a move, or a line between a coarse
    route's corners), so the cells within ``cells`` are among its first ``cells + 1``: those go
    to one kernel call (:func:`_in_sight`), not a Python loop over them."""
    rows = np.array(path[: math.floor(cells) + 1], dtype=np.int64)
    carrot = path[_in_sight(np.ascontiguousarray(occupancy), rows, cells, at[0], at[1])]
    return carrot if carrot != path[0] or len(path) == 1 else path[1]


@compiled("boolean(boolean[:, ::1], float64, float64, float64, float64, int64, boolean)")
def _sampled_free(
    occupancy: BoolGrid, ax: float, ay: float, bx: float, by: float, steps: int, centred: bool
) -> bool:
    """The ``steps`` points evenly from ``a`` to ``b`` (``numpy.linspace``'s) all on free cells
    of the window: cell centres at whole coordinates (``centred``: rounded), or cell corners
    (floored)."""
    height, width = occupancy.shape
    step = 1.0 / (steps - 1) if steps > 1 else 0.0
    for i in range(steps):
        t = 1.0 if 0 < i == steps - 1 else i * step
        x, y = ax + t * (bx - ax), ay + t * (by - ay)
        cx, cy = (
            (int(np.rint(x)), int(np.rint(y))) if centred else (int(np.floor(x)), int(np.floor(y)))
        )
        if not (0 <= cx < width and 0 <= cy < height) or occupancy[cy, cx]:
            return False
    return True


@inlined
def _step(path: npt.NDArray[np.int64], k: int) -> float:
    """The length of the step into row ``k`` of ``path``, ``sqrt(dx^2 + dy^2)``: for whole
    cells the float ``math.hypot`` gives (every pair up to 1100 checked)."""
    dx, dy = path[k, 0] - path[k - 1, 0], path[k, 1] - path[k - 1, 1]
    return math.sqrt(dx * dx + dy * dy)


@compiled("int64(boolean[:, ::1], int64[:, ::1], float64, float64, float64)")
def _in_sight(
    occupancy: BoolGrid, path: npt.NDArray[np.int64], cells: float, ax: float, ay: float
) -> int:
    """The last row of ``path`` within ``cells`` of travel along it (its steps' lengths by
    :func:`_step`) that is seen from ``(ax, ay)`` (window cells, fractional) with
    every row before it: the straight line to each one's centre on free cells only, sampled
    every third of a cell. 0 when the first step is not."""
    count: int = path.shape[0]
    travelled = 0.0
    for k in range(1, count):
        travelled += _step(path, k)
        bx, by = path[k, 0] + 0.5, path[k, 1] + 0.5
        steps = math.ceil(max(abs(bx - ax), abs(by - ay)) * 3) + 1
        if travelled > cells or not _sampled_free(occupancy, ax, ay, bx, by, steps, False):
            return k - 1
    return count - 1


@compiled("int64[:, ::1](int64[:, ::1], int64, int64, boolean[:, ::1], int64, int64)")
def _ahead(
    route: npt.NDArray[np.int64], ox: int, oy: int, occupancy: BoolGrid, x: int, y: int
) -> npt.NDArray[np.int64]:
    """The route on from window cell ``(x, y)``, in window cells: that cell, then the
    ``route``'s cells (world cells, the window's origin at ``(ox, oy)``) after the first one
    nearest it; none if the route has no cells, or one outside the window or on an obstacle.
    In Python loops, the check and the search for the nearest made a call of
    :meth:`Navigator._route` 55 us on average, and the cells on, listed, 13."""
    height, width = occupancy.shape
    nearest, least = -1, 0
    for k in range(route.shape[0]):
        cx, cy = route[k, 0] - ox, route[k, 1] - oy
        if not (0 <= cx < width and 0 <= cy < height) or occupancy[cy, cx]:
            return np.empty((0, 2), dtype=np.int64)
        d = (cx - x) ** 2 + (cy - y) ** 2
        if nearest < 0 or d < least:
            nearest, least = k, d
    if nearest < 0:
        return np.empty((0, 2), dtype=np.int64)
    ahead = np.empty((route.shape[0] - nearest, 2), dtype=np.int64)
    ahead[0, 0], ahead[0, 1] = x, y
    for k in range(nearest + 1, route.shape[0]):
        ahead[k - nearest, 0], ahead[k - nearest, 1] = route[k, 0] - ox, route[k, 1] - oy
    return ahead


@compiled("boolean(boolean[:, ::1], int64, int64, int64, int64)")
def _line_free(occupancy: BoolGrid, ax: int, ay: int, bx: int, by: int) -> bool:
    """:func:`line_free` between the centres of cells ``a`` and ``b``."""
    steps = max(abs(bx - ax), abs(by - ay)) * 3 + 1
    return _sampled_free(occupancy, ax, ay, bx, by, steps, True)


@compiled("int64[:, ::1](boolean[:, ::1], int64[:, ::1], int64, int64, int64, int64)")
def _drawn_back(
    occupancy: BoolGrid, coarse: npt.NDArray[np.int64], sx: int, sy: int, tx: int, ty: int
) -> npt.NDArray[np.int64]:
    """The coarse route's corners on the fine cells: the start, a free fine cell of each coarse
    cell between (it has one: the pooling says so), the target; none if a straight line
    between two of them crosses a blocked cell (:func:`line_free`'s test). One kernel: the
    Python loops over the corners and lines were 75 of a route's 130 us at 160^2."""
    height, width = occupancy.shape
    n = max(coarse.shape[0], 2)  # start and target in one coarse cell: a line between them
    corners = np.empty((n, 2), dtype=np.int64)
    corners[0, 0], corners[0, 1] = sx, sy
    corners[n - 1, 0], corners[n - 1, 1] = tx, ty
    for k in range(1, n - 1):
        x, y = coarse[k, 0], coarse[k, 1]
        fx, fy = min(2 * x + 1, width - 1), min(2 * y + 1, height - 1)
        for dx, dy in ((1, 1), (0, 0), (1, 0), (0, 1)):
            cx, cy = min(2 * x + dx, width - 1), min(2 * y + dy, height - 1)
            if not occupancy[cy, cx]:
                fx, fy = cx, cy
                break
        corners[k, 0], corners[k, 1] = fx, fy
    for k in range(n - 1):
        (ax, ay), (bx, by) = corners[k], corners[k + 1]
        if not _line_free(occupancy, ax, ay, bx, by):
            return np.empty((0, 2), dtype=np.int64)
    return corners


def toward(start: Cell, target: Cell, cells: float) -> Cell:
    """The cell on the straight line from ``start`` to ``target``, at most ``cells`` away."""
    dx, dy = target[0] - start[0], target[1] - start[1]
    length = math.hypot(dx, dy)
    if length <= cells:
        return target
    return (start[0] + round(dx * cells / length), start[1] + round(dy * cells / length))


def path_length_cells(path: Sequence[Cell]) -> float:
    """The sum of the steps' lengths (``math.dist`` is ``math.hypot`` of the differences)."""
    return sum(map(math.dist, path, path[1:]))


def along(path: npt.NDArray[np.int64], cells: float) -> Cell:
    """The first cell of ``path`` (a row each) at least ``cells`` from its start (path
    length), or its end."""
    x, y = path[_along(path, cells)].tolist()
    return (x, y)


@compiled("int64(int64[:, ::1], float64)")
def _along(path: npt.NDArray[np.int64], cells: float) -> int:
    """:func:`along`'s row, its steps' lengths summed by :func:`_step` (in a Python loop over
    the route's cells this was 13 us a tick)."""
    count: int = path.shape[0]
    travelled = 0.0
    for k in range(1, count):
        travelled += _step(path, k)
        if travelled >= cells:
            return k
    return count - 1
