"""The kernels' machine code is cached per version of the whole core, not per file."""

from __future__ import annotations

from pathlib import Path

import numba

from companion.core import compiled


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
