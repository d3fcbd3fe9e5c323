"""`companion run`'s flight logs: an MCAP per run under systemd's StateDirectory, bounded."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.core.record import TickRecord
from companion.shell.config import LogSection
from companion.shell.flight_log import read
from companion.shell.service_log import SIZE_CHECK_TICKS, ServiceLog
from tests.test_summary import tick

pytestmark = pytest.mark.own_clock


def service_log(tmp_path: Path, **limits: float) -> ServiceLog:
    config = LogSection(enabled=True, **limits)
    return ServiceLog(config, "drone7", 0.25, {"STATE_DIRECTORY": str(tmp_path / "state")})


def test_a_run_is_one_mcap_under_the_state_directory_that_reads_back(tmp_path: Path) -> None:
    flights = service_log(tmp_path)
    records: list[TickRecord] = [tick(k * 0.05) for k in range(30)]
    for record in records:
        flights.tick(record)
    flights.close()
    assert flights.path.parent == tmp_path / "state" / "flights"
    log = read(flights.path)
    assert (log.header.mode, log.header.vehicle, log.header.scenario) == ("service", "drone7", None)
    assert log.ticks == records
    assert flights.writer.log.ticks == []  # not kept in memory as well


def test_a_log_past_max_file_mb_is_closed_and_the_next_begun(tmp_path: Path) -> None:
    flights = service_log(tmp_path, max_file_mb=1e-6)  # one byte: every size check rolls
    first = flights.path
    for k in range(SIZE_CHECK_TICKS):
        flights.tick(tick(k * 0.05))
    assert flights.path != first
    flights.close()
    assert len(read(first).ticks) == SIZE_CHECK_TICKS


def test_the_oldest_logs_go_when_all_of_them_pass_max_total_mb(tmp_path: Path) -> None:
    folder = tmp_path / "state" / "flights"
    folder.mkdir(parents=True)
    old = [folder / f"flight-2026010{i}T000000.000000Z.mcap" for i in range(1, 5)]
    for path in old:
        path.write_bytes(b"x" * 400_000)
    flights = service_log(tmp_path, max_file_mb=0.5, max_total_mb=1.5)  # room for 1 MB of old
    flights.close()
    assert [p.exists() for p in old] == [False, False, True, True]
    assert flights.path.exists()
