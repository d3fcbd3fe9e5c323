"""The live view: ``companion sim --view`` serves Foxglove's protocol on loopback, and a client
speaking it sees every channel and decodes the grids and the scene."""

from __future__ import annotations

import asyncio
import re
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from companion.shell.live_view import TOPICS, ellipse, runs
from tests.aio import run
from tests.foxglove_client import connect

SCHEMAS = {
    "/companion/occupancy": "foxglove.Grid",
    "/companion/potential": "foxglove.Grid",
    "/companion/scene": "foxglove.SceneUpdate",
    "/companion/pose": "foxglove.PoseInFrame",
    "/companion/setpoint": "foxglove.PoseInFrame",
    "/companion/log": "foxglove.Log",
}


def test_a_foxglove_client_sees_the_channels_and_decodes_a_grid_and_a_scene(
    tmp_path: Path,
) -> None:
    async def watch() -> None:
        sim = await asyncio.create_subprocess_exec(
            *[sys.executable, "-m", "companion", "sim", "--lockstep", "--speed", "2"],
            *["--view", "0", "--log", str(tmp_path / "f.mcap"), "--plot", str(tmp_path / "f.png")],
            stderr=asyncio.subprocess.PIPE,
            cwd=tmp_path,
        )
        try:
            assert sim.stderr is not None
            url = None
            async with asyncio.timeout(30):
                while url is None:
                    line = (await sim.stderr.readline()).decode()
                    assert line, "companion sim ended before it served the view"
                    found = re.search(r"live view: (ws://127\.0\.0\.1:\d+)", line)
                    url = found.group(1) if found else None
            async with connect(url) as client:
                channels = await client.advertised(set(TOPICS))
                assert {t: c["schemaName"] for t, c in channels.items()} == SCHEMAS
                await client.subscribe("/companion/occupancy", "/companion/scene")
                _, grid = await client.message("/companion/occupancy", 20)
                assert grid.frame_id == "map"
                assert grid.cell_size.x == pytest.approx(0.25)
                assert grid.column_count * grid.cell_stride == grid.row_stride
                rows = len(grid.data) // grid.row_stride
                assert rows == grid.column_count  # the square window
                assert set(grid.data) <= {0, 100}
                assert 100 in set(grid.data)  # the trap's walls
                while True:  # the first scenes may come before take-off
                    _, scene = await client.message("/companion/scene")
                    ids = {e.id for e in scene.entities}
                    if "vehicle" in ids and any(e.id == "plan" and e.lines for e in scene.entities):
                        break
                assert {"vehicle", "plan", "virtual"} <= ids
        finally:
            if sim.returncode is None:
                sim.send_signal(signal.SIGTERM)
            await sim.wait()

    run(watch(), timeout=90)


@pytest.mark.parametrize("cov", [[[0.04, 0.0], [0.0, 0.01]], [[0.02, 0.015], [0.015, 0.03]]])
def test_a_tracks_ellipse_has_the_covariances_2_sigma_axes(cov: list[list[float]]) -> None:
    matrix = np.array(cov)
    values, vectors = np.linalg.eigh(matrix)
    major, minor, angle = ellipse(matrix[0, 0], matrix[0, 1], matrix[1, 1])
    assert (major, minor) == pytest.approx((4 * np.sqrt(values[1]), 4 * np.sqrt(values[0])))
    north, east = vectors[:, 1]  # the major axis, [n, e]
    assert abs(np.cos(angle) * east + np.sin(angle) * north) == pytest.approx(1.0)  # ENU x, y


@given(arrays(np.bool_, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_the_virtual_cells_runs_cover_exactly_the_set_cells_each_run_as_long_as_it_goes(
    cells: np.ndarray,
) -> None:
    drawn = np.zeros_like(cells)
    for y, start, end in runs(cells):
        assert not drawn[y, start:end].any()  # no cell drawn twice
        drawn[y, start:end] = True
        assert start == 0 or not cells[y, start - 1]
        assert end == cells.shape[1] or not cells[y, end]
    assert (drawn == cells).all()
