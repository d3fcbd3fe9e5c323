"""Machine code for the planner's inner loops (numba): a grid search steps one cell at a time, and
a Python loop over cells costs microseconds each where compiled code costs nanoseconds.

Every kernel is compiled for one explicit signature when its module is imported, never on its
first call: a first call that compiled would stall the control tick for seconds. The machine code
is cached on disk (``__pycache__`` beside the source, or ``NUMBA_CACHE_DIR``), so an import after
the first takes milliseconds.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np
import numpy.typing as npt

Kernel = TypeVar("Kernel", bound=Callable[..., Any])


def compiled(signature: str) -> Callable[[Kernel], Kernel]:
    """Compile the decorated function now for ``signature`` (numba's notation), cached."""
    return cast(Callable[[Kernel], Kernel], numba.njit(signature, cache=True, nogil=True))


def inlined(fn: Kernel) -> Kernel:
    """A helper of kernels, compiled with its first caller for the types it is called with
    (LLVM inlines it there)."""
    return cast(Kernel, numba.njit(cache=True, nogil=True)(fn))


@inlined
def doubled(rows: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """``rows`` at the start of an array of twice as many rows, for a buffer that grows.
    Element by element: numba compiles a slice copy for seconds."""
    out = np.empty((2 * rows.shape[0], rows.shape[1]), dtype=rows.dtype)
    for i in range(rows.shape[0]):
        for k in range(rows.shape[1]):
            out[i, k] = rows[i, k]
    return out
