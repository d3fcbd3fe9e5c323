"""The comparative study's mechanics: problems, budgets, refusals, the growth fit."""

from __future__ import annotations

import math

import pytest

from companion.study.config import FloydConfig, StudyConfig
from companion.study.sweep import Sample, Study, Sweep, random_problem, run

pytestmark = pytest.mark.own_clock


def fake_sample(planner: str, cells: int, time_ms: float) -> Sample:
    side = math.isqrt(cells)
    return Sample(
        planner, "random", "m", side, cells, 0.1, 0, time_ms, 1, True, 1.0, 1.0, 1.0, 1, None
    )


def test_growth_exponent_is_the_log_log_slope() -> None:
    study = Study([fake_sample("p", c, 0.003 * c**1.5) for c in (256, 1024, 4096, 16384)])
    assert study.exponents()["p"] == pytest.approx(1.5)


def test_random_problems_repeat_and_connect_their_endpoints() -> None:
    first, again = random_problem(24, 0.3, 1), random_problem(24, 0.3, 1)
    assert (first.grid.blocked == again.grid.blocked).all()
    assert (first.start, first.goal) == (again.start, again.goal)
    assert first.optimal is not None
    assert first.optimal > 0


def test_a_refusing_planner_is_skipped_with_its_reason() -> None:
    config = StudyConfig(floyd=FloydConfig(max_cells=300))
    study = run(
        Sweep(sizes=(16, 24), densities=(0.1,), seeds=1, planners=("floyd",), config=config)
    )
    assert [s.cells for s in study.samples] == [256]
    assert "above the limit of 300" in study.skipped["floyd"]


def test_a_planner_over_its_time_budget_gets_no_larger_grid() -> None:
    study = run(Sweep(sizes=(16, 32), densities=(0.1,), seeds=2, planners=("ga",), budget_s=0.001))
    assert {s.cells for s in study.samples} == {256}
    assert len(study.samples) == 2  # both problems of the size that exceeded the budget ran
    assert "over the 0.001 s budget at 1024 cells" in study.skipped["ga"]


def test_progress_is_reported_up_to_done() -> None:
    seen: list[tuple[int, int]] = []
    run(
        Sweep(sizes=(8,), densities=(0.0,), seeds=1, planners=("astar", "apf")),
        progress=lambda done, total, label: seen.append((done, total)),
    )
    assert seen[0][0] == 0
    assert seen[-1][0] == seen[-1][1]
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)
