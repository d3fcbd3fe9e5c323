"""Long work shows progress: the bar's lines off a terminal, and the real-time suite's live line."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from companion.cli.progress import ProgressBar
from companion.core.record import TruthRecord
from sim import suite
from sim.scenario import load, resolve
from tests.test_summary import log_of, tick

pytestmark = pytest.mark.own_clock


def test_off_a_terminal_a_line_comes_per_tenth_and_at_least_every_every_s() -> None:
    quiet, chatty = io.StringIO(), io.StringIO()
    for bar in (ProgressBar(quiet, every_s=1e6), ProgressBar(chatty, every_s=0)):
        for label in ("a: 1 s", "a: 2 s", "a: 3 s"):
            bar(0, 4, label)  # one flight running, none done
        bar(1, 4, "a")
    assert quiet.getvalue().count("\n") == 2  # the first call, then the first tenth passed
    assert chatty.getvalue().count("\n") == 4
    assert "a: 3 s" in chatty.getvalue()


def test_the_real_time_suite_says_the_running_flights_time_and_distance_to_goal() -> None:
    scenario, _ = load(resolve("u-trap"))
    lines: list[tuple[int, int, str]] = []
    live = suite._live(suite.Entry(scenario, Path("/")), 3, 10, lambda *a: lines.append(a))
    gx, ge = scenario.goal.position
    there = TruthRecord(t=12.0, position=(gx - 3.0, ge, -5.0), speed_mps=1.0, clearance_m=2.0)
    live(log_of([], [there]), tick(12.04))
    assert lines == [(3, 10, "u-trap: 12 s, 3.0 m to the goal")]
