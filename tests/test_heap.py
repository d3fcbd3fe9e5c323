"""The compiled searches' heap pops what Python's heapq pops, in the same sequence."""

from __future__ import annotations

import heapq

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.core import heap

pytestmark = pytest.mark.own_clock

Row = tuple[float, float, float, float]


@given(st.lists(st.tuples(st.integers(0, 5), st.integers(-3, 0), st.booleans()), max_size=300))
def test_pops_come_out_in_key_tie_order_sequence(steps: list[tuple[int, int, bool]]) -> None:
    """Keys and ties collide often here, the order (the push's count) settles them; a pop after
    some pushes asks the heap while it grows from one row, as a search does."""
    rows, size = np.empty((1, 4)), 0
    reference: list[Row] = []
    popped, expected = [], []
    for order, (key, tie, pop_after) in enumerate(steps):
        entry = (float(key), float(tie), float(order), float(order))
        rows = heap.push(rows, size, *entry[:3], order)
        heapq.heappush(reference, entry)
        size += 1
        if pop_after:
            popped.append(tuple(rows[0]))
            heap.pop(rows, size)
            size -= 1
            expected.append(heapq.heappop(reference))
    while size:
        popped.append(tuple(rows[0]))
        heap.pop(rows, size)
        size -= 1
        expected.append(heapq.heappop(reference))
    assert popped == expected
