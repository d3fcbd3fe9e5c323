"""A fixed cadence at jittered ticks: as often as asked, and no burst after a stall."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.cadence import Cadence

pytestmark = pytest.mark.own_clock


def jittered_ticks(seconds: float, start: float = 0.0) -> list[float]:
    """20 Hz control ticks, each up to 2 ms early or late."""
    rng = np.random.default_rng(3)
    n = round(seconds * 20)
    return [start + k / 20 + float(rng.uniform(-0.002, 0.002)) for k in range(n)]


@pytest.mark.parametrize("period_s", [0.1, 0.2, 1.0])
def test_at_jittered_ticks_it_is_due_as_often_as_its_period_asks(period_s: float) -> None:
    """A period after the last time gave 77 of 100 at 0.1 s; the cadence gives them all."""
    cadence = Cadence(period_s)
    due = sum(cadence.due(t) for t in jittered_ticks(10.0))
    assert due == round(10.0 / period_s)


def test_after_a_stall_it_starts_again_without_a_burst() -> None:
    cadence = Cadence(0.1)
    before = [t for t in jittered_ticks(1.0) if cadence.due(t)]
    after = [t for t in jittered_ticks(1.0, start=3.0) if cadence.due(t)]
    assert len(before) == len(after) == 10
    assert after[1] - after[0] > 0.09  # not due at every tick until it has caught up
