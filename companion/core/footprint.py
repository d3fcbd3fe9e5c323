"""The signed distance to an obstacle's footprint: a disc, or a box along the axes, swept along a
segment (a mover's path to the horizon; none for a still one). One formula, for compiled code:
the governor's clearances (``companion/core/pipeline.py``) and the simulator's truth
(``sim/world.py``)."""

from __future__ import annotations

import math

from companion.core.compiled import inlined


@inlined
def footprint_distance(
    north: float,
    east: float,
    centre_north: float,
    centre_east: float,
    sweep_north: float,
    sweep_east: float,
    half_north: float,
    half_east: float,
    circle: bool,
) -> float:
    """From ``(north, east)`` to the footprint at the centre's nearest point along its sweep
    [m], negative inside: a disc of radius ``half_north``, or a box of half sizes ``half_north``
    and ``half_east``. With no sweep, from the centre itself (no projection: an infinite point
    stays infinitely far, not NaN)."""
    dn, de = north - centre_north, east - centre_east
    if sweep_north != 0.0 or sweep_east != 0.0:
        length2 = max(sweep_north * sweep_north + sweep_east * sweep_east, 1e-12)
        u = min(max((dn * sweep_north + de * sweep_east) / length2, 0.0), 1.0)
        dn, de = dn - u * sweep_north, de - u * sweep_east
    if circle:
        return math.hypot(dn, de) - half_north
    qn, qe = abs(dn) - half_north, abs(de) - half_east
    return math.hypot(max(qn, 0.0), max(qe, 0.0)) + min(max(qn, qe), 0.0)
