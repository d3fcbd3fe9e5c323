"""``companion plan`` end to end: the example, every shared map, JSON, pictures, bad input."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from companion.cli import main
from companion.study.movingai import parse_scenarios
from tests.conftest import REPO, map_names
from tests.processes import COMPANION

pytestmark = pytest.mark.own_clock

PNG = b"\x89PNG\r\n\x1a\n"


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict[str, object]:
    assert main([*argv, "--json"]) == 0
    result: dict[str, object] = json.loads(capsys.readouterr().out)
    return result


def test_paper_example_with_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out.png"
    assert main(["plan", "--example", "paper", "--plot", str(out)]) == 0
    assert "reached the goal" in capsys.readouterr().out
    assert out.read_bytes().startswith(PNG)


def test_json_has_the_documented_fields(capsys: pytest.CaptureFixture[str]) -> None:
    summary = run_json(capsys, "plan", "--example", "paper")
    assert {
        "planner",
        "reached",
        "length",
        "steps",
        "path",
        "virtual_obstacles",
        "time_ms",
        "reason",
    } <= summary.keys()
    assert summary["planner"] == "apf"
    assert summary["reached"] is True
    assert summary["reason"] is None
    assert summary["path"][0] == [0, 0]  # type: ignore[index]
    assert summary["path"][-1] == [3, 4]  # type: ignore[index]


@pytest.mark.parametrize("name", map_names())
def test_first_scenario_row_of_every_shared_map(
    movingai: Path, name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    row = parse_scenarios(movingai / name.replace(".map", "-random-1.scen"))[0]
    summary = run_json(
        capsys,
        "plan",
        str(movingai / name),
        "--start",
        f"{row.start[0]},{row.start[1]}",
        "--goal",
        f"{row.goal[0]},{row.goal[1]}",
    )
    assert summary["reached"] is True
    assert summary["path"][-1] == list(row.goal)  # type: ignore[index]
    assert float(summary["length"]) >= row.optimal_length - 1e-6  # type: ignore[arg-type]


def companion(*argv: str) -> subprocess.CompletedProcess[str]:
    """The installed console script, as a user runs it."""
    return subprocess.run([COMPANION, *argv], capture_output=True, text=True, timeout=60, cwd=REPO)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["plan", "nowhere.map", "--start", "0,0", "--goal", "1,1"], "cannot read"),
        (["plan", "configs/planner.toml", "--start", "0,0", "--goal", "1,1"], "type octile"),
        (["plan", "--example", "paper", "--start", "0;0"], "not a cell"),
        (["plan", "--example", "paper", "--goal", "9,9"], "outside the 4 x 5 grid"),
        (["plan", "--example", "paper", "--start", "1,2"], "blocked"),
        (["plan", "--example", "paper", "--planner", "magic"], "invalid choice"),
        (["plan", "--example", "paper", "--config", "nowhere.toml"], "cannot read"),
    ],
    ids=["missing-map", "not-a-map", "bad-cell", "outside", "blocked", "planner", "config"],
)
def test_bad_input_is_one_line_and_exit_2(argv: list[str], message: str) -> None:
    done = companion(*argv)
    assert done.returncode == 2
    assert done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert message in lines[0]
    assert "Traceback" not in done.stderr


def test_map_without_endpoints_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", str(REPO / "configs/planner.toml")]) == 2
    assert "--start X,Y and --goal X,Y" in capsys.readouterr().err


def test_unreached_plan_still_exits_0(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    walled = tmp_path / "walled.map"
    walled.write_text("type octile\nheight 1\nwidth 3\nmap\n.@.\n")
    summary = run_json(capsys, "plan", str(walled), "--start", "0,0", "--goal", "2,0")
    assert summary["reached"] is False
    assert summary["reason"] == "unreachable"


@pytest.mark.parametrize("planner", ["apf", "astar", "dijkstra", "floyd", "dp", "ga"])
def test_every_planner_plans_a_moving_ai_row_with_the_same_fields(
    movingai: Path, planner: str, capsys: pytest.CaptureFixture[str]
) -> None:
    scen = movingai / "room-32-32-4-random-1.scen"
    summary = run_json(capsys, "plan", "--scen", str(scen), "--row", "2", "--planner", planner)
    row = parse_scenarios(scen)[2]
    assert summary["planner"] == planner
    assert summary["optimal"] == row.optimal_length
    assert summary["path"][0] == list(row.start)  # type: ignore[index]
    if summary["reached"]:
        assert summary["length_ratio"] == pytest.approx(
            float(summary["length"]) / row.optimal_length
        )  # type: ignore[arg-type]
    if planner in ("astar", "dijkstra", "floyd", "dp"):
        assert summary["length_ratio"] == pytest.approx(1.0, abs=1e-6)


def test_floyd_on_a_large_map_is_refused_naming_the_limit(movingai: Path) -> None:
    done = companion(
        "plan", "--scen", str(movingai / "den312d-random-1.scen"), "--planner", "floyd"
    )
    assert done.returncode == 2
    assert "above the limit of 2048 ([floyd] max_cells)" in done.stderr


def test_scen_row_out_of_range_is_refused(movingai: Path) -> None:
    done = companion("plan", "--scen", str(movingai / "maze-32-32-2-random-1.scen"), "--row", "999")
    assert done.returncode == 2
    assert "--row 999 is not in 0..332" in done.stderr


def test_bench_quick_writes_csv_json_and_plots_with_the_shipped_maps(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    done = companion("bench", "--quick", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "growth exponent" in done.stdout
    assert "s left" in done.stderr  # the progress bar reported while it ran
    report = json.loads((out / "bench.json").read_text())
    planners = {s["planner"] for s in report["samples"]}
    assert {"apf", "astar", "dijkstra", "floyd", "dp", "ga"} <= planners
    assert {"pyastar2d", "networkx"} <= planners  # the reference extra is in the dev set-up
    assert set(report["exponents"]) >= {"apf", "astar", "dp"}
    assert {s["source"] for s in report["samples"]} == {"random", "movingai"}
    exact = [s for s in report["samples"] if s["planner"] in ("astar", "dijkstra", "dp")]
    assert all(s["reached"] and s["length_ratio"] == pytest.approx(1.0) for s in exact)
    header = (out / "bench.csv").read_text().splitlines()[0].split(",")
    assert {"planner", "cells", "time_ms", "reached", "length_ratio", "nodes_expanded"} <= set(
        header
    )
    for png in ("time_vs_cells.png", "quality.png"):
        assert (out / png).read_bytes().startswith(PNG)


def test_only_input_errors_are_exit_2_a_bug_keeps_its_traceback(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from companion import cli
    from companion.study import planners

    def broken(*args: object) -> None:
        raise ValueError("a bug, not bad input")

    monkeypatch.setitem(planners.PLANNERS, "apf", broken)
    with pytest.raises(ValueError, match="a bug"):
        cli.main(["plan", "--example", "paper"])
