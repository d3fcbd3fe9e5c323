"""A binary min-heap for compiled searches: one row per entry, ``key, tie, order, node``, popped
in that lexicographic order. A row is one cache line, so a sift touches one line per level; the
heap grows by doubling (the caller keeps the returned array). Start one as ``np.empty((n, 4))``.
Both are spliced into the search that calls them (``compiled.spliced``)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from companion.core.compiled import doubled, inlined, spliced

Heap = npt.NDArray[np.float64]


@inlined
def _before(heap: Heap, i: int, j: int) -> bool:
    """Entry ``i`` pops before entry ``j``."""
    for k in range(3):
        if heap[i, k] != heap[j, k]:
            return bool(heap[i, k] < heap[j, k])
    return False


@inlined
def _swap(heap: Heap, i: int, j: int) -> None:
    for k in range(4):
        heap[i, k], heap[j, k] = heap[j, k], heap[i, k]


@spliced
def push(heap: Heap, size: int, key: float, tie: float, order: float, node: int) -> Heap:
    """Add an entry to the ``size`` in ``heap``; returns the heap (a larger one when it grew)."""
    if size == heap.shape[0]:
        heap = doubled(heap)
    heap[size, 0], heap[size, 1], heap[size, 2], heap[size, 3] = key, tie, order, node
    i = size
    while i > 0 and _before(heap, i, (i - 1) // 2):
        _swap(heap, i, (i - 1) // 2)
        i = (i - 1) // 2
    return heap


@spliced
def pop(heap: Heap, size: int) -> None:
    """Remove the first entry of the ``size`` in ``heap`` (read it at ``heap[0]`` before)."""
    size -= 1
    for k in range(4):
        heap[0, k] = heap[size, k]
    i = 0
    while 2 * i + 1 < size:
        m = 2 * i + 1
        if m + 1 < size and _before(heap, m + 1, m):
            m += 1
        if not _before(heap, m, i):
            break
        _swap(heap, m, i)
        i = m
