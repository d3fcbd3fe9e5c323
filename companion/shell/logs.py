"""How the daemon's log lines look: one JSON object per line for journald, plain text for a person.

Under systemd, stderr is the journal's stream and systemd says so in ``JOURNAL_STREAM``
(``<device>:<inode>`` of that stream, systemd.exec(5)); then a line is JSON that
``journalctl -o cat | jq`` reads, its ``level`` one of journald's names. On a terminal, a
line is ``time level logger: message``.
"""

from __future__ import annotations

import datetime
import json
import logging
import os
import sys
from typing import Literal

Format = Literal["auto", "json", "text"]

PRIORITY = {"DEBUG": 7, "INFO": 6, "WARNING": 4, "ERROR": 3, "CRITICAL": 2}
"""syslog priorities, as journald files them."""


def under_journald(stream_fd: int = 2) -> bool:
    """Whether ``stream_fd`` is the stream systemd connected to the journal."""
    device_inode = os.environ.get("JOURNAL_STREAM", "")
    if ":" not in device_inode:
        return False
    try:
        st = os.fstat(stream_fd)
    except OSError:
        return False
    return device_inode == f"{st.st_dev}:{st.st_ino}"


class JsonFormatter(logging.Formatter):
    """``{"time", "level", "priority", "logger", "message"}``, and the exception if any."""

    def format(self, record: logging.LogRecord) -> str:
        line = {
            "time": datetime.datetime.fromtimestamp(record.created, datetime.UTC).isoformat(
                timespec="milliseconds"
            ),
            "level": record.levelname,
            "priority": PRIORITY.get(record.levelname, 6),
            "logger": record.name,
            "message": record.getMessage(),
        }
        if record.exc_info:
            line["exception"] = self.formatException(record.exc_info)
        return json.dumps(line)


def configure(level: str, form: Format = "auto") -> None:
    """Send the daemon's logs to stderr, as JSON under journald (``auto``) or as asked."""
    handler = logging.StreamHandler(sys.stderr)
    as_json = form == "json" or (form == "auto" and under_journald())
    handler.setFormatter(
        JsonFormatter()
        if as_json
        else logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s", "%H:%M:%S")
    )
    logging.basicConfig(level=level, handlers=[handler], force=True)
    # the live view's server says "Shutdown complete" and each client's coming and going
    logging.getLogger("foxglove").setLevel(max(logging.WARNING, logging.getLevelName(level)))
