"""``companion plan`` end to end: the example, every shared map, JSON, pictures, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from companion.cli import main
from companion.movingai import parse_scenarios
from tests.conftest import REPO, map_names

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
    script = Path(sys.executable).with_name("companion")
    return subprocess.run(
        [str(script), *argv], capture_output=True, text=True, timeout=60, cwd=REPO
    )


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
