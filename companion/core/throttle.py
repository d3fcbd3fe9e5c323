"""A bounded log rate: one line per key per interval, and at most ``burst`` lines per interval in
all, however many keys a hostile peer invents. Remembers only keys it let through recently, so
its memory is bounded by ``burst``. Time comes in as ``now``; the counters that matter are kept
elsewhere (status), this only decides whether a person sees one more line.
"""

from __future__ import annotations

import math
from collections.abc import Hashable


class Throttle:
    def __init__(self, interval_s: float, burst: int = 20) -> None:
        self.interval_s = interval_s
        self.burst = burst
        self.last: dict[Hashable, float] = {}
        self.suppressed = 0

    def allow(self, key: Hashable, now: float) -> bool:
        """Whether a line about ``key`` may be logged at ``now`` (and it is then remembered)."""
        if now - self.last.get(key, -math.inf) < self.interval_s:
            self.suppressed += 1
            return False
        if len(self.last) >= self.burst:
            self.last = {k: t for k, t in self.last.items() if now - t < self.interval_s}
            if len(self.last) >= self.burst:
                self.suppressed += 1
                return False
        self.last[key] = now
        return True
