"""The lockstep suite's worker processes, forked from a server that imported the flights'
modules once.

A spawned worker imported the simulator, the core and their compiled kernels itself (1.8 s),
after the suite's own process had imported them too, while the other core waited. A fork
server imports them once, and started first (:func:`start`), it does so while the suite's
process imports its own and reads its scenarios. A fresh interpreter all the same: nothing is
inherited from the suite's process or its threads. Light on purpose: importing this module
imports nothing of the flights.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.pool
from multiprocessing import forkserver

FLIGHT_MODULES = ["sim.suite"]
"""What a worker needs to fly (``sim.suite._fly``), imported by the server before it forks."""


def _context() -> multiprocessing.context.ForkServerContext:
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(FLIGHT_MODULES)
    return context


def start() -> None:
    """Start the fork server now, so its imports overlap this process's own."""
    _context()
    forkserver.ensure_running()


def pool(jobs: int) -> multiprocessing.pool.Pool:
    """``jobs`` worker processes forked from the server (started if it is not yet). Its
    ``with`` ends the workers however the block ends: an executor's waited for every flight
    queued, and once the suite's process was stopped (SIGTERM) its workers waited for ever on
    a task queue whose writing end they held themselves, and the server, whose pipe they held
    open, waited for them."""
    return _context().Pool(jobs)
