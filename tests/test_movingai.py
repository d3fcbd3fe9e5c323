"""Reading Moving AI maps and scenarios, including the shared benchmark files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from companion.errors import MapFormatError
from companion.study.movingai import parse_map, parse_scenarios
from tests.conftest import map_names

pytestmark = pytest.mark.own_clock

SMALL = "type octile\nheight 2\nwidth 3\nmap\n.@T\nGSW\n"


@pytest.mark.parametrize("name", map_names())
def test_every_shared_map_and_scenario_file_reads(movingai: Path, name: str) -> None:
    grid = parse_map(movingai / name)
    scen = movingai / name.replace(".map", "-random-1.scen")
    rows = parse_scenarios(scen)
    assert rows
    for row in rows:
        assert (row.width, row.height) == (grid.width, grid.height)
        assert grid.is_free(row.start)
        assert grid.is_free(row.goal)


def test_terrain_letters(tmp_path: Path) -> None:
    path = tmp_path / "small.map"
    path.write_text(SMALL)
    np.testing.assert_array_equal(
        parse_map(path).blocked, [[False, True, True], [False, False, True]]
    )


@pytest.mark.parametrize(
    "text", [SMALL.replace("\n", "\r\n"), SMALL.rstrip("\n")], ids=["crlf", "no-final-newline"]
)
def test_line_end_variants_are_accepted(tmp_path: Path, text: str) -> None:
    path = tmp_path / "variant.map"
    path.write_bytes(text.encode())
    assert parse_map(path).blocked.shape == (2, 3)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("type tile\n", "type octile"),
        ("type octile\nheight x\n", "height N"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n", "height 2, file has 1 rows"),
        ("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", ":6: row has 2 cells"),
        ("type octile\nheight 1\nwidth 3\nmap\n.X.\n", "unknown terrain 'X'"),
    ],
    ids=["type", "height", "rows", "width", "terrain"],
)
def test_malformed_maps_name_the_problem(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.map"
    path.write_text(text)
    with pytest.raises(MapFormatError, match=message):
        parse_map(path)


def test_scenario_precision_is_recorded(tmp_path: Path) -> None:
    path = tmp_path / "a.scen"
    path.write_text("version 1\n0\tmaps/a.map\t3\t2\t0\t0\t2\t1\t2.41421\n")
    (row,) = parse_scenarios(path)
    assert row.map_name == "a.map"
    assert (row.start, row.goal, row.decimals) == ((0, 0), (2, 1), 5)
