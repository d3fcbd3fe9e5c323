"""The kernels' machine code is cached per version of the whole core, not per file."""

from __future__ import annotations

import os
from pathlib import Path

import numba
import pytest

from companion.core import compiled

pytestmark = pytest.mark.own_clock


def test_a_change_to_any_core_module_moves_the_cache_to_a_new_folder(tmp_path: Path) -> None:
    """Numba checks a cached kernel against its own file only: search.py's A* cached on the
    old heap.py ran the old heap after heap.py changed. A new folder per version cannot."""
    sources = tmp_path / "core"
    sources.mkdir()
    (sources / "heap.py").write_text("ARITY = 2\n")
    (sources / "search.py").write_text("from heap import ARITY\n")
    (sources / "notes.txt").write_text("not a module")
    first = compiled.cache_folder(sources, tmp_path / "cache")
    assert first.parent == tmp_path / "cache"
    assert compiled.cache_folder(sources, tmp_path / "cache") == first
    (sources / "notes.txt").write_text("still not a module")
    assert compiled.cache_folder(sources, tmp_path / "cache") == first
    (sources / "heap.py").write_text("ARITY = 4\n")  # the helper's file only
    assert compiled.cache_folder(sources, tmp_path / "cache") != first


def test_numba_caches_the_kernels_in_the_folder_of_this_core() -> None:
    folder = Path(numba.config.CACHE_DIR)  # type: ignore[attr-defined]  # untyped
    assert folder == compiled.cache_folder(compiled.HERE, folder.parent)
    assert folder.name.startswith("kernels-")


def test_other_versions_kernels_unused_for_a_month_are_deleted_and_ours_kept(
    tmp_path: Path,
) -> None:
    """Each upgrade left its kernels behind; a version used lately (another checkout sharing
    the cache) keeps them, and ours is marked used."""
    ours, recent, old = (tmp_path / f"kernels-{n}" for n in ("ours", "recent", "old"))
    for folder in (recent, old):
        (folder / "core").mkdir(parents=True)
        (folder / "core" / "search.nbc").write_bytes(b"machine code")
    now = 1_000_000_000.0
    os.utime(recent, (now - 86400, now - 86400))
    os.utime(old, (now - 31 * 86400, now - 31 * 86400))
    (tmp_path / "kernels-notes.txt").write_text("not a folder")
    assert compiled.prune(ours, now) == [old]
    assert not old.exists()
    assert recent.exists()
    assert ours.is_dir()
    assert ours.stat().st_mtime == now
    assert (tmp_path / "kernels-notes.txt").exists()
