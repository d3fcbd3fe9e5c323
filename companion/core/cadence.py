"""Something done every ``period_s`` on a fixed cadence, at control ticks that come a little
early or late. "A period after the last time" waited at 20 Hz for the first tick a whole period
on: every 2 or 3 ticks, about 7.7 a second where 10 were asked for. After a gap (a stall) the
cadence starts again from then, with no burst to catch up. Time comes in as ``now``.
"""

from __future__ import annotations

import math


class Cadence:
    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.next_s = -math.inf

    def due(self, now: float) -> bool:
        """Whether it is due at ``now`` (and, if so, the next time is set)."""
        if now < self.next_s:
            return False
        self.next_s += self.period_s
        if self.next_s <= now:
            self.next_s = now + self.period_s
        return True
