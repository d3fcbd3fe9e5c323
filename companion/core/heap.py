"""A binary min-heap for compiled searches: one row per entry, ``key, tie, order, node``, popped
in that lexicographic order. A row is 32 bytes, two to a cache line, so a sift touches a line a
level; the heap grows by doubling (the caller keeps the returned array). Start one as
``np.empty((n, 4))``. Both are spliced into the search that calls them (``compiled.spliced``).
Both move a hole, not the entry (rows shift into it, the entry is written once where it
belongs), and a pop takes the hole to the bottom by the first-popping child, then the last
entry up into it (Floyd's), one comparison a level where sifting the last entry down took two."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from companion.core.compiled import doubled, inlined, spliced

Heap = npt.NDArray[np.float64]


@inlined
def _before(heap: Heap, i: int, key: float, tie: float, order: float) -> bool:
    """Entry ``i`` pops before the entry ``key, tie, order``."""
    if heap[i, 0] != key:
        return bool(heap[i, 0] < key)
    if heap[i, 1] != tie:
        return bool(heap[i, 1] < tie)
    return bool(heap[i, 2] < order)


@inlined
def _move(heap: Heap, to: int, row: int) -> None:
    for k in range(4):
        heap[to, k] = heap[row, k]


@inlined
def _place(heap: Heap, hole: int, key: float, tie: float, order: float, node: float) -> None:
    """The entry ``key, tie, order, node`` into ``hole`` or, shifting rows down into the hole,
    above it where it belongs."""
    while hole > 0 and not _before(heap, (hole - 1) // 2, key, tie, order):
        _move(heap, hole, (hole - 1) // 2)
        hole = (hole - 1) // 2
    heap[hole, 0], heap[hole, 1], heap[hole, 2], heap[hole, 3] = key, tie, order, node


@spliced
def push(heap: Heap, size: int, key: float, tie: float, order: float, node: int) -> Heap:
    """Add an entry to the ``size`` in ``heap``; returns the heap (a larger one when it grew)."""
    if size == heap.shape[0]:
        heap = doubled(heap)
    _place(heap, size, key, tie, order, node)
    return heap


@spliced
def pop(heap: Heap, size: int) -> None:
    """Remove the first entry of the ``size`` in ``heap`` (read it at ``heap[0]`` before)."""
    size -= 1
    hole = 0
    while 2 * hole + 1 < size:
        child = 2 * hole + 1
        if child + 1 < size and _before(
            heap, child + 1, heap[child, 0], heap[child, 1], heap[child, 2]
        ):
            child += 1
        _move(heap, hole, child)
        hole = child
    _place(heap, hole, heap[size, 0], heap[size, 1], heap[size, 2], heap[size, 3])
