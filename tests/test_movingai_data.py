"""The Moving AI files the package ships are the benchmark's, byte for byte, and well formed.

The optimal lengths their scenario rows list are checked against our own searches in
``test_planners.py``; here: the checksums, and that every row fits its map.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from companion.study.movingai import benchmark_folder, locate, parse_map, parse_scenarios
from tests.conftest import map_names

pytestmark = pytest.mark.own_clock

FOLDER = benchmark_folder()


def sums() -> dict[str, str]:
    lines = (FOLDER / "SHA256SUMS").read_text().splitlines()
    return {name: digest for digest, name in (line.split() for line in lines)}


def test_every_shipped_file_is_listed_and_matches_its_checksum() -> None:
    listed = sums()
    present = {
        str(p.relative_to(FOLDER))
        for p in FOLDER.rglob("*")
        if p.is_file() and p.suffix in (".map", ".scen")
    }
    assert present == set(listed)
    for name, digest in listed.items():
        assert hashlib.sha256((FOLDER / name).read_bytes()).hexdigest() == digest, name


@pytest.mark.parametrize("name", map_names())
def test_every_scenario_row_fits_its_map_with_passable_ends(name: str) -> None:
    grid = parse_map(FOLDER / name)
    for scen in (
        FOLDER / name.replace(".map", "-random-1.scen"),
        FOLDER / "grid-scen" / f"{name}.scen",
    ):
        if not scen.exists():
            continue
        rows = parse_scenarios(scen)
        assert rows, scen
        for row in rows:
            assert row.map_name == name
            assert (row.width, row.height) == (grid.width, grid.height)
            assert grid.is_free(row.start), row
            assert grid.is_free(row.goal), row


def test_a_movingai_name_is_found_in_the_shipped_folder(tmp_path: Path) -> None:
    assert locate("movingai:room-32-32-4.map", tmp_path) == FOLDER / "room-32-32-4.map"
    assert locate("room.map", tmp_path) == tmp_path / "room.map"
