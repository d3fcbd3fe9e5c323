"""`companion run` in its own process, as on a drone, for a simulator to be flown by: the
benchmarks, the soak, the real-time fleet and the stop tests start and stop it this one way."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from companion.shell.config import CompanionConfig, as_toml

STOP_S = 15.0
"""How long a stopped process has to brake, hold and exit before it is killed (systemd's unit
gives it as long)."""


def start(config: CompanionConfig, folder: Path, *args: str, **popen: Any) -> subprocess.Popen[Any]:
    """``config`` written to ``folder/<vehicle id>.toml`` and ``companion run`` started on it;
    ``args`` go after the config (``--log-level WARNING``), ``popen`` to :class:`subprocess.Popen`
    (where its output goes, its environment)."""
    path = folder / f"{config.vehicle.id}.toml"
    path.write_text(as_toml(config))
    command = [sys.executable, "-m", "companion", "run", "--config", str(path), *args]
    return subprocess.Popen(command, **popen)


def stop(process: subprocess.Popen[Any]) -> None:
    """SIGTERM, as systemd stops the service; SIGKILL if it has not exited in ``STOP_S``."""
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(STOP_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5)


@contextlib.contextmanager
def running(
    config: CompanionConfig, folder: Path, *args: str, **popen: Any
) -> Iterator[subprocess.Popen[Any]]:
    """:func:`start`, then :func:`stop` however the block ends."""
    process = start(config, folder, *args, **popen)
    try:
        yield process
    finally:
        stop(process)
