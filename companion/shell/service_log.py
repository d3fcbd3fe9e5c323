"""Flight logs of ``companion run``: one MCAP per run in ``[log] folder``, bounded on disk.

A relative folder is under ``$STATE_DIRECTORY`` when systemd runs the service (its
``StateDirectory=``, ``/var/lib/companion``), else under the working directory. A file is
closed and the next begun past ``max_file_mb``; the oldest files go when all of them pass
``max_total_mb`` (checked at start and at each new file, so a log never fills the disk).
"""

from __future__ import annotations

import datetime
import logging
import os
import time
from collections.abc import Mapping
from pathlib import Path

from companion.core.record import Header, TickRecord
from companion.core.scene import Scene
from companion.shell.config import LogSection
from companion.shell.flight_log import FlightLogWriter

log = logging.getLogger(__name__)

SIZE_CHECK_TICKS = 200
"""Ticks between two looks at the file's size (10 s at 20 Hz)."""


def log_folder(config: LogSection, environ: Mapping[str, str] = os.environ) -> Path:
    state = environ.get("STATE_DIRECTORY", "").split(":")[0]
    return Path(state) / config.folder if state else config.folder


class ServiceLog:
    """``tick`` and ``scene`` are the daemon's recorder and scene sink; ``epoch_s`` its epoch."""

    def __init__(
        self,
        config: LogSection,
        vehicle: str,
        resolution_m: float,
        environ: Mapping[str, str] = os.environ,
    ) -> None:
        self.config = config
        self.folder = log_folder(config, environ)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.vehicle = vehicle
        self.resolution_m = resolution_m
        self.epoch_s = time.time()
        self.ticks = 0
        self.path, self.writer = self._begin()

    def _begin(self) -> tuple[Path, FlightLogWriter]:
        now = datetime.datetime.now(datetime.UTC)
        path = self.folder / f"flight-{now:%Y%m%dT%H%M%S.%f}Z.mcap"
        self._prune(keep=path)
        header = Header(
            mode="service",
            created=now.isoformat(timespec="seconds"),
            resolution_m=self.resolution_m,
            vehicle=self.vehicle,
        )
        writer = FlightLogWriter(header, path, self.epoch_s, keep=False)
        log.info("flight log: %s", path)
        return path, writer

    def _prune(self, keep: Path) -> None:
        files = sorted(self.folder.glob("flight-*.mcap"))
        sizes = [f.stat().st_size for f in files]
        budget = self.config.max_total_mb * 1e6 - self.config.max_file_mb * 1e6  # room for one
        while files and sum(sizes) > max(budget, 0.0) and files[0] != keep:
            oldest, _ = files.pop(0), sizes.pop(0)
            oldest.unlink(missing_ok=True)
            log.info("flight log: removed %s (over max_total_mb)", oldest.name)

    def tick(self, record: TickRecord) -> None:
        self.writer.tick(record)
        self.ticks += 1
        if self.ticks % SIZE_CHECK_TICKS == 0 and self._size() > self.config.max_file_mb * 1e6:
            self.writer.close()
            self.path, self.writer = self._begin()

    def _size(self) -> int:
        try:
            return self.path.stat().st_size
        except OSError:
            return 0

    def scene(self, scene: Scene) -> None:
        sink = self.writer.scene_sink(0.0)  # the daemon's clock is UNIX time
        if sink is not None:
            sink(scene)

    def close(self) -> None:
        self.writer.close()
