"""A progress bar for long work: redrawn in place on a terminal, a line per tenth elsewhere."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """Call with ``(done, total, label)``; shows the fraction done, the rate and the time left."""

    def __init__(self, stream: TextIO = sys.stderr, width: int = 28) -> None:
        self.stream = stream
        self.width = width
        self.began = time.monotonic()
        self.tty = stream.isatty()
        self.last_tenth = -1

    def __call__(self, done: int, total: int, label: str) -> None:
        fraction = done / total if total else 1.0
        elapsed = time.monotonic() - self.began
        left = elapsed / fraction - elapsed if fraction > 0 else 0.0
        filled = round(self.width * fraction)
        text = (
            f"[{'#' * filled}{'.' * (self.width - filled)}] {fraction:4.0%} "
            f"{elapsed:4.0f} s, ~{left:.0f} s left  {label}"
        )
        if self.tty:
            end = "\n" if done >= total else ""
            self.stream.write(f"\r{text[:110]:<110}{end}")
        elif int(fraction * 10) > self.last_tenth:
            self.last_tenth = int(fraction * 10)
            self.stream.write(text + "\n")
        self.stream.flush()
