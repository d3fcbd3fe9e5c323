"""Scenario files: the shipped set loads; bad files are refused naming the file and the key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sim.scenario import SHIPPED, ScenarioError, load, resolve
from tests.conftest import REPO

pytestmark = pytest.mark.own_clock

GOOD = """
name = "t"
time_limit_s = 30
[vehicle]
start = [0.0, 0.0]
altitude_m = 5.0
[goal]
position = [20.0, 0.0]
"""

SHIPPED_NAMES = sorted(p.stem for p in SHIPPED.glob("*.toml"))


def test_every_kind_of_world_is_shipped() -> None:
    assert {
        "paper-example",
        "u-trap",
        "narrow-passage",
        "symmetric",
        "forest",
        "moving-obstacle",
        "movingai-room",
    } <= set(SHIPPED_NAMES)


@pytest.mark.parametrize("name", SHIPPED_NAMES)
def test_shipped_scenarios_load(name: str, movingai: Path) -> None:
    scenario, world = load(resolve(name))
    assert scenario.name == name
    assert world.clearance(scenario.vehicle.start, 0.0) >= scenario.vehicle.radius_m


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("colour = 'red'\n", "unknown key 'colour'"),
        (
            "[[obstacles]]\nkind = 'cylinder'\ncenter = [5.0, 5.0]\nradius = -1.0\n",
            "obstacles[0].radius = -1.0: Input should be greater than 0",
        ),
        ("[[obstacles]]\nkind = 'box'\ncenter = [5.0, 5.0]\n", "missing key 'obstacles[0].size'"),
        (
            "[[obstacles]]\nkind = 'cylinder'\ncenter = [0.2, 0.0]\nradius = 1.0\n",
            "vehicle.start = [0.0, 0.0] is inside or within vehicle.radius_m",
        ),
        (
            "[[obstacles]]\nkind = 'polygon'\nvertices = [[0, 5], [4, 5], [1, 6], [0, 9]]\n",
            "not convex",
        ),
        ("[world]\nmap = 'missing.map'\n", "world.map:"),
        ("[sensor]\ndropout = 1.5\n", "sensor.dropout = 1.5"),
        ("[[obstacles]]\nkind = 'sphere'\n", "obstacles[0]"),
    ],
    ids=[
        "unknown",
        "negative-radius",
        "missing",
        "start-inside",
        "concave",
        "no-map",
        "dropout",
        "bad-kind",
    ],
)
def test_bad_scenarios_name_the_file_and_key(tmp_path: Path, extra: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(
        GOOD.replace("[vehicle]", extra + "[vehicle]")
        if extra.startswith("colour")
        else GOOD + extra
    )
    with pytest.raises(ScenarioError) as error:
        load(path)
    assert message in str(error.value)
    assert str(path) in str(error.value)
    assert "\n" not in str(error.value)


def test_python_m_sim_refuses_a_bad_file_with_one_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace("altitude_m = 5.0", "altitude_m = -5.0"))
    done = subprocess.run(
        [sys.executable, "-m", "sim", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1
    assert "vehicle.altitude_m = -5.0" in done.stderr
    assert "Traceback" not in done.stderr


def test_unknown_scenario_name_lists_the_shipped_ones() -> None:
    with pytest.raises(ScenarioError, match="u-trap"):
        resolve("no-such-scenario")
