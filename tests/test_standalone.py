"""A clone with nothing beside it flies the shipped Moving AI room and seeded map flights.

The clone is the repository's tracked (and not ignored) files copied into a fresh folder with no
``shared`` folder anywhere above it, run from its own source tree.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from companion.study.movingai import benchmark_folder

pytestmark = [pytest.mark.own_clock, pytest.mark.xdist_group("standalone")]  # one clone

REPO = Path(__file__).resolve().parents[1]
OUTSIDE = "/".join(("..", "shared"))  # the folder beside the repo that a clone does not have


def tracked_files() -> list[str]:
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=REPO,
        capture_output=True,
        check=True,
    )
    return [name for name in listed.stdout.decode().split("\0") if name and (REPO / name).is_file()]


@pytest.fixture(scope="module")
def clone(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("alone") / "companion"
    for name in tracked_files():
        target = root / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, target)
    assert not any((parent / "shared").exists() for parent in root.parents)
    return root


def companion(clone: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``python -m companion`` from the clone's own source, not the installed checkout."""
    env = {k: v for k, v in os.environ.items() if k != "COMPANION_MOVINGAI_DIR"}
    env |= {"PYTHONPATH": str(clone), "COMPANION_NO_PROGRESS": "1"}
    return subprocess.run(
        [sys.executable, "-m", "companion", *args],
        cwd=clone,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def test_no_tracked_file_points_outside_the_repository() -> None:
    offenders = [
        name
        for name in tracked_files()
        if not name.endswith((".png", ".map", ".scen"))
        and OUTSIDE in (REPO / name).read_text(errors="replace")
    ]
    assert offenders == []


def test_the_clone_runs_its_own_source(clone: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-c", "import companion; print(companion.__file__)"],
        cwd=clone,
        env={**os.environ, "PYTHONPATH": str(clone)},
        capture_output=True,
        text=True,
        check=True,
    )
    assert Path(done.stdout.strip()).is_relative_to(clone)


def test_a_clone_flies_the_movingai_room_and_seeded_map_flights(
    clone: Path, tmp_path: Path
) -> None:
    """The maps are the clone's own: the room's (``movingai:`` names the package's folder) and
    seed 1's, a Moving AI random map."""
    folder, out = tmp_path / "scenarios", tmp_path / "suite-out"
    folder.mkdir()
    shutil.copy(clone / "sim" / "scenarios" / "movingai-room.toml", folder)
    done = companion(
        clone, "suite", "--lockstep", "--scenarios", str(folder), "--seeds", "3", "--out", str(out)
    )
    assert done.returncode == 0, done.stdout + done.stderr
    flown = {p.stem for p in (out / "logs").glob("*.mcap")}
    assert flown == {"movingai-room", "forest-s0", "random-32-32-20-s1", "trap-s2"}
    assert "| movingai-room | yes | 0 |" in done.stdout
    assert "targets met" in done.stdout


def test_the_installed_wheel_carries_the_maps_and_finds_them(clone: Path, tmp_path: Path) -> None:
    """Built and installed as a user would (no source tree on the path), the package's own
    lookup finds every map inside the installed package."""
    dist, site = tmp_path / "dist", tmp_path / "site"
    pip = [sys.executable, "-m", "pip", "-q"]
    python(*pip[1:], "wheel", "--no-deps", "--no-build-isolation", "-w", str(dist), str(clone))
    (wheel,) = dist.glob("companion-*.whl")
    python(*pip[1:], "install", "--no-deps", "--target", str(site), str(wheel))
    probe = (
        "import sys; sys.path.insert(0, sys.argv[1]);"
        "from companion.study.movingai import benchmark_folder;"
        "f = benchmark_folder(); print(f); print(len(list(f.glob('*.map'))))"
    )
    folder, count = python("-I", "-c", probe, str(site), cwd=tmp_path).split()
    assert Path(folder).is_relative_to(site)
    assert int(count) == len(list(benchmark_folder().glob("*.map")))


def python(*args: str, cwd: Path | None = None) -> str:
    """Run this interpreter with ``args``; its output, or the test fails with its errors."""
    done = subprocess.run(
        [sys.executable, *args], cwd=cwd, capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr
    return done.stdout
