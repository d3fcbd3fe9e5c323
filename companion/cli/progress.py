"""A progress bar for long work: redrawn in place on a terminal (at most 10 times a second);
elsewhere a line per tenth done, and one at least every ``every_s`` while work goes on."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """Call with ``(done, total, label)``; shows the fraction done, the rate and the time left."""

    def __init__(self, stream: TextIO = sys.stderr, width: int = 28, every_s: float = 10.0) -> None:
        self.stream = stream
        self.width = width
        self.every_s = every_s
        self.began = time.monotonic()
        self.tty = stream.isatty()
        self.last_tenth = -1
        self.last_write = -float("inf")

    def __call__(self, done: int, total: int, label: str) -> None:
        fraction = done / total if total else 1.0
        now = time.monotonic()
        elapsed = now - self.began
        tenth = int(fraction * 10)
        due = now - self.last_write >= (0.1 if self.tty else self.every_s)
        if not (due or tenth > self.last_tenth or done >= total):
            return
        self.last_write, self.last_tenth = now, max(tenth, self.last_tenth)
        left = elapsed / fraction - elapsed if fraction > 0 else 0.0
        filled = round(self.width * fraction)
        text = (
            f"[{'#' * filled}{'.' * (self.width - filled)}] {fraction:4.0%} "
            f"{elapsed:4.0f} s, ~{left:.0f} s left  {label}"
        )
        if self.tty:
            end = "\n" if done >= total else ""
            self.stream.write(f"\r{text[:110]:<110}{end}")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
