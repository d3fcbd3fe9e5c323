"""The flight log on disk: one JSON object per line, so a run can be replayed, judged and plotted.

Line 1 is the :class:`~companion.core.record.Header`; then the tick and truth records
(``companion/core/record.py``) in time order per kind. Reading checks every line and names the
first bad one.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from pydantic import ValidationError

from companion.core.record import BODY, FORMAT, Header, Record, TickRecord, TruthRecord
from companion.errors import FlightLogError


@dataclass
class FlightLog:
    header: Header
    ticks: list[TickRecord] = field(default_factory=list)
    truth: list[TruthRecord] = field(default_factory=list)


class FlightLogWriter:
    """Keeps records as they come, from any thread, and appends them to ``path`` if given:
    ``with FlightLogWriter(header, path) as w:``; ``w.log`` is the flight so far."""

    def __init__(self, header: Header, path: Path | None = None) -> None:
        self.log = FlightLog(header)
        self._lock = threading.Lock()
        self._file: IO[str] | None = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = path.open("w", encoding="utf-8")
        self._write(header)

    def _write(self, record: Record) -> None:
        if self._file is None:
            return
        line = record.model_dump_json() + "\n"
        with self._lock:
            self._file.write(line)

    def tick(self, record: TickRecord) -> None:
        self.log.ticks.append(record)
        self._write(record)

    def truth(self, record: TruthRecord) -> None:
        self.log.truth.append(record)
        self._write(record)

    def close(self) -> None:
        with self._lock:
            if self._file is not None:
                self._file.close()

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _lines(path: Path) -> Iterator[tuple[int, str]]:
    try:
        with path.open(encoding="utf-8") as f:
            yield from ((n, line) for n, line in enumerate(f, 1) if line.strip())
    except (OSError, UnicodeDecodeError) as exc:
        raise FlightLogError(f"{path}: cannot read: {exc}") from None


def read(path: Path) -> FlightLog:
    """Read and check a flight log; raise :class:`FlightLogError` naming the first bad line."""
    log: FlightLog | None = None
    for number, line in _lines(path):
        try:
            if log is None:
                log = FlightLog(Header.model_validate_json(line))
                continue
            record = BODY.validate_json(line)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"]) or "(line)"
            raise FlightLogError(
                f"{path}:{number}: {where}: {first['msg']} (is this a {FORMAT} file?)"
            ) from None
        if isinstance(record, TickRecord):
            log.ticks.append(record)
        else:
            log.truth.append(record)
    if log is None:
        raise FlightLogError(f"{path}: empty (a {FORMAT} file starts with its header line)")
    log.ticks.sort(key=lambda r: r.t)
    log.truth.sort(key=lambda r: r.t)
    return log
