"""Machine code for the planner's inner loops (numba): a grid search steps one cell at a time, and
a Python loop over cells costs microseconds each where compiled code costs nanoseconds.

Every kernel is compiled for one explicit signature when its module is imported, never on its
first call: a first call that compiled would stall the control tick for seconds. The machine code
is cached on disk (under ``__pycache__`` beside this file, or ``NUMBA_CACHE_DIR``), so an import
after the first takes milliseconds, in a folder per version of the core (:func:`cache_folder`).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numba
import numpy as np
import numpy.typing as npt
from numba.core.typing.templates import Signature

Kernel = TypeVar("Kernel", bound=Callable[..., Any])


def cache_folder(sources: Path, base: Path) -> Path:
    """``base`` / a hash of every module in ``sources``. Numba checks a cached kernel against its
    own file only: one whose helper in another module had changed (the heap, a grid rule) loaded
    the machine code of the old helper, here and after an upgrade."""
    digest = hashlib.sha256()
    for path in sorted(sources.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return base / f"kernels-{digest.hexdigest()[:16]}"


STALE_S = 30 * 86400.0
"""Another version's kernels unused this long are deleted (:func:`prune`)."""


def prune(folder: Path, now: float, stale_s: float = STALE_S) -> list[Path]:
    """Mark ``folder`` (this version's kernels) used at ``now`` and delete its siblings (other
    versions' kernels) unused for ``stale_s``: each upgrade left one behind, about 1.5 MB, for
    ever. Two versions may share the cache, so only the long unused go; a folder that cannot be
    touched or deleted is left as it is. Returns the folders deleted."""
    with contextlib.suppress(OSError):
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder, (now, now))
    deleted = []
    for other in folder.parent.glob("kernels-*"):
        with contextlib.suppress(OSError):
            if other != folder and other.is_dir() and now - other.stat().st_mtime > stale_s:
                shutil.rmtree(other)
                deleted.append(other)
    return deleted


HERE = Path(__file__).parent
FOLDER = cache_folder(HERE, Path(os.environ.get("NUMBA_CACHE_DIR") or HERE / "__pycache__"))
numba.config.CACHE_DIR = str(FOLDER)  # type: ignore[attr-defined]  # numba's config is untyped


def compiled(signature: str | Signature) -> Callable[[Kernel], Kernel]:
    """Compile the decorated function now for ``signature`` (numba's notation, or its types
    where a string cannot name them: a structured array's record), cached."""
    return cast(Callable[[Kernel], Kernel], numba.njit(signature, cache=True, nogil=True))


def inlined(fn: Kernel) -> Kernel:
    """A helper of kernels, compiled with its first caller for the types it is called with
    (LLVM inlines it there)."""
    return cast(Kernel, numba.njit(cache=True, nogil=True)(fn))


def spliced(fn: Kernel) -> Kernel:
    """A helper numba splices into each caller's code itself, where LLVM left it a call
    (compiled on its own, or :func:`inlined`): the heap's sifts (A* 0.67-0.84 x the time with
    them spliced in). Measured, not a rule: splicing every helper in (the move rule, a buffer's
    doubling) made A* 1.3-1.6 x slower, and the move rule alone the window's travel 2-3 x."""
    return cast(Kernel, numba.njit(inline="always", cache=True, nogil=True)(fn))


@inlined
def doubled(rows: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """``rows`` at the start of an array of twice as many rows, for a buffer that grows.
    Element by element: numba compiles a slice copy for seconds."""
    out = np.empty((2 * rows.shape[0], rows.shape[1]), dtype=rows.dtype)
    for i in range(rows.shape[0]):
        for k in range(rows.shape[1]):
            out[i, k] = rows[i, k]
    return out
