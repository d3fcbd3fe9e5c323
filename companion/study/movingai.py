"""Moving AI grid benchmark files: ``.map`` occupancy and ``.scen`` scenarios.

Format (N. Sturtevant, "Benchmarks for Grid-Based Pathfinding", 2012)::

    type octile
    height H
    width W
    map
    <H rows of W characters>

``.``, ``G`` and ``S`` are passable; ``@``, ``O``, ``T`` and ``W`` are blocked. A scenario row is
``bucket  map  width  height  start_x  start_y  goal_x  goal_y  optimal_length`` (tab separated),
after a ``version 1`` line. CRLF line ends and a missing final newline are accepted.

The benchmark files the product uses ship inside the package (``companion/data/movingai``, with
their provenance); ``$COMPANION_MOVINGAI_DIR`` points elsewhere. A path written ``movingai:NAME``
(in a scenario file, on the command line) names a file of that folder.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from companion.core.grid import Cell, Grid
from companion.errors import MapFormatError
from companion.textfile import read_bounded

MAX_CELLS = 2048 * 2048
"""The largest map read: 4.2 M cells (the planner's arrays then take a few hundred MB)."""
MAX_FILE_BYTES = 16 << 20
"""A map of MAX_CELLS with its header and line ends is under 16 MiB."""

PASSABLE = frozenset(".GS")
BLOCKED = frozenset("@OTW")
SCHEME = "movingai:"
ENVIRONMENT = "COMPANION_MOVINGAI_DIR"


def benchmark_folder() -> Path:
    """The folder of Moving AI maps: ``$COMPANION_MOVINGAI_DIR``, else the package's own copy."""
    override = os.environ.get(ENVIRONMENT)
    if override:
        return Path(override)
    shipped = resources.files("companion") / "data" / "movingai"
    if not isinstance(shipped, Path):  # a zipped install; the package is always unpacked
        raise RuntimeError(f"the Moving AI data is not on the file system: {shipped}")
    return shipped


def locate(reference: str | Path, base: Path) -> Path:
    """The file ``reference`` names: ``movingai:NAME`` in :func:`benchmark_folder`, a relative
    path under ``base``, an absolute path as it is."""
    text = str(reference)
    if text.startswith(SCHEME):
        return benchmark_folder() / text.removeprefix(SCHEME)
    return base / reference


@dataclass(frozen=True)
class Scenario:
    """One row of a ``.scen`` file."""

    map_name: str
    width: int
    height: int
    start: Cell
    goal: Cell
    optimal_length: float
    decimals: int
    """Decimals the file printed the optimal length with (its precision)."""


def _lines(path: Path) -> list[str]:
    try:
        text = read_bounded(path, MAX_FILE_BYTES, MapFormatError).decode("ascii")
    except UnicodeDecodeError as exc:
        raise MapFormatError(f"{path}: not an ASCII text file") from exc
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return lines


def _header_int(path: Path, lines: list[str], index: int, key: str) -> int:
    parts = lines[index].split() if index < len(lines) else []
    if len(parts) != 2 or parts[0] != key or not parts[1].isdigit() or int(parts[1]) == 0:
        raise MapFormatError(f"{path}:{index + 1}: expected '{key} N' with N > 0")
    return int(parts[1])


def parse_map(path: Path) -> Grid:
    """Read a Moving AI ``.map`` file into a grid."""
    lines = _lines(path)
    if not lines or lines[0].strip() != "type octile":
        raise MapFormatError(f"{path}:1: expected 'type octile' (is this a Moving AI .map file?)")
    height = _header_int(path, lines, 1, "height")
    width = _header_int(path, lines, 2, "width")
    if height * width > MAX_CELLS:
        raise MapFormatError(
            f"{path}: {width} x {height} cells, more than the {MAX_CELLS} a plan may take"
        )
    if len(lines) < 4 or lines[3].strip() != "map":
        raise MapFormatError(f"{path}:4: expected 'map'")
    rows = lines[4:]
    if len(rows) != height:
        raise MapFormatError(f"{path}: header says height {height}, file has {len(rows)} rows")
    for number, row in enumerate(rows, start=5):
        if len(row) != width:
            raise MapFormatError(f"{path}:{number}: row has {len(row)} cells, width is {width}")
        unknown = set(row) - PASSABLE - BLOCKED
        if unknown:
            raise MapFormatError(f"{path}:{number}: unknown terrain {''.join(sorted(unknown))!r}")
    chars = np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8).reshape(height, width)
    blocked = np.isin(chars, np.frombuffer("".join(sorted(BLOCKED)).encode(), dtype=np.uint8))
    return Grid(blocked)


def parse_scenarios(path: Path) -> list[Scenario]:
    """Read every row of a Moving AI ``.scen`` file."""
    lines = _lines(path)
    if not lines or lines[0].split() != ["version", "1"]:
        raise MapFormatError(f"{path}:1: expected 'version 1' (is this a Moving AI .scen file?)")
    scenarios = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split("\t")
        if len(fields) != 9:
            raise MapFormatError(f"{path}:{number}: expected 9 tab-separated fields")
        try:
            w, h, sx, sy, gx, gy = (int(f) for f in fields[2:8])
            optimal = float(fields[8])
        except ValueError as exc:
            raise MapFormatError(f"{path}:{number}: {exc}") from exc
        decimals = len(fields[8].partition(".")[2].strip())
        scenarios.append(
            Scenario(Path(fields[1]).name, w, h, (sx, sy), (gx, gy), optimal, decimals)
        )
    return scenarios
