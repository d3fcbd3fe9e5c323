"""The ``companion`` command under test, started as from a terminal, a line of its output
waited for, the processes it started (read from ``/proc``), and waiting for them to end."""

from __future__ import annotations

import contextlib
import os
import selectors
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

COMPANION = str(Path(sys.executable).with_name("companion"))
"""The ``companion`` command of the environment the tests run in."""
AS_FROM_A_TERMINAL = (
    "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
    "os.execv(sys.argv[1], sys.argv[1:])"
)
"""SIGINT at its default, as a terminal leaves it: a pytest-xdist worker ignores it, and an
ignored signal stays ignored across exec, so Python would install no KeyboardInterrupt."""


def from_a_terminal(args: list[str], cwd: Path, **popen: Any) -> subprocess.Popen[str]:
    """``args`` running with SIGINT at its default, its output piped as text."""
    return subprocess.Popen(
        [sys.executable, "-c", AS_FROM_A_TERMINAL, *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )


def wait_for_line(process: subprocess.Popen[str], needle: str, timeout: float) -> str:
    """Read the process's stderr until a line holds ``needle``, within ``timeout`` seconds."""
    assert process.stderr is not None
    selector = selectors.DefaultSelector()
    selector.register(process.stderr, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    seen = ""
    while time.monotonic() < deadline:
        if selector.select(deadline - time.monotonic()):
            line = process.stderr.readline()
            seen += line
            if needle in line:
                return seen
            if not line:
                break
    raise AssertionError(f"no {needle!r} from the process within {timeout} s:\n{seen}")


def descendants(pid: int) -> list[int]:
    """Every process below ``pid``: its children, theirs, and so on."""
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, IndexError, ValueError):  # one that ended meanwhile
            parents[int(stat.parent.name)] = int(stat.read_text().rsplit(")", 1)[1].split()[1])
    found, frontier = [], [pid]
    while frontier:
        below = [child for child, parent in parents.items() if parent in frontier]
        found += below
        frontier = below
    return found


def still_running(pids: list[int], timeout: float) -> list[int]:
    """Those of ``pids`` still running after up to ``timeout`` seconds, each waited for by its
    pidfd (readable once it has exited, a child of another process or not)."""
    deadline = time.monotonic() + timeout
    left = []
    for pid in pids:
        try:
            fd = os.pidfd_open(pid)
        except ProcessLookupError:  # gone already
            continue
        with selectors.DefaultSelector() as selector, contextlib.closing(os.fdopen(fd)) as f:
            selector.register(f, selectors.EVENT_READ)
            if not selector.select(max(deadline - time.monotonic(), 0.0)):
                left.append(pid)
    return left
