"""The seed paper's worked example ("Results & Analysis"), built in.

A 4 x 5 grid (x in 0..4, y in 0..5), three obstacles of side 1 centred at (1.5, 4.5), (1.5, 2.5) and
(3.5, 2.5), the goal at (3.5, 4.5), the start at (0.5, 0.5), C = 1 (delta = 0.2, l = 1, s = 4).

Where the paper departs from its own formulas (docs/method.md): its P_g column is right and is
reproduced exactly, but its g table does not follow the Hwang-Ahuja formula (it lists 5, 1, 3 at
(0.5, 0.5) where the formula gives 10, 6, 10 at the cell's corner index), and every "Pi" it prints
is g + 0.64 rather than p_max / (1 + g), so its P and final-potential tables are not reproduced.
"""

from __future__ import annotations

import numpy as np

from companion.core.grid import Cell, Grid
from companion.core.potential import add_square

WIDTH, HEIGHT = 4, 5
OBSTACLE_CENTRES: tuple[tuple[float, float], ...] = ((1.5, 4.5), (1.5, 2.5), (3.5, 2.5))
OBSTACLE_SIDE = 1.0
GOAL_CENTRE = (3.5, 4.5)
START_CENTRE = (0.5, 0.5)
ATTRACTION_GAIN = 1.0
DELTA = 0.2


def centre_to_cell(centre: tuple[float, float]) -> Cell:
    """The cell whose centre is ``(x + 0.5, y + 0.5)``."""
    return (int(np.floor(centre[0])), int(np.floor(centre[1])))


START: Cell = centre_to_cell(START_CENTRE)
GOAL: Cell = centre_to_cell(GOAL_CENTRE)


def grid() -> Grid:
    """The example's 4 x 5 occupancy grid."""
    blocked = np.zeros((HEIGHT, WIDTH), dtype=np.bool_)
    for centre in OBSTACLE_CENTRES:
        add_square(blocked, centre, OBSTACLE_SIDE)
    return Grid(blocked)
