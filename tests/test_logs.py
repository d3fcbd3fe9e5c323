"""The daemon's log lines: JSON for journald when systemd says stderr is its stream, else text."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import pytest

from companion.shell import logs

pytestmark = pytest.mark.own_clock


def test_stderr_is_the_journal_only_when_journal_stream_names_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with (tmp_path / "stream").open("w") as stream:
        st = os.fstat(stream.fileno())
        monkeypatch.setenv("JOURNAL_STREAM", f"{st.st_dev}:{st.st_ino}")
        assert logs.under_journald(stream.fileno())
        monkeypatch.setenv("JOURNAL_STREAM", f"{st.st_dev}:{st.st_ino + 1}")
        assert not logs.under_journald(stream.fileno())  # a child's stderr redirected elsewhere
        monkeypatch.delenv("JOURNAL_STREAM")
        assert not logs.under_journald(stream.fileno())


def test_a_json_line_has_the_level_journald_files_it_under() -> None:
    record = logging.LogRecord(
        "companion", logging.WARNING, "x.py", 1, "refused %s", ("land",), None
    )
    line = json.loads(logs.JsonFormatter().format(record))
    assert line["message"] == "refused land"
    assert (line["level"], line["priority"], line["logger"]) == ("WARNING", 4, "companion")
    assert line["time"].endswith("+00:00")
