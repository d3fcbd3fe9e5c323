"""Imports run one way: cli -> shell, study -> core; the product never imports the simulator."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.own_clock

PACKAGE = Path(__file__).resolve().parents[1] / "companion"
LEAVES = {"companion.errors", "companion.textfile", "companion.tomlfile"}
ALLOWED = {
    "core": {"core"},
    "shell": {"core", "shell"},
    "study": {"core", "study"},
    "cli": {"core", "shell", "study", "cli", "sim"},
}


def imported(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_each_package_imports_only_downwards(package: str) -> None:
    wrong = {}
    for path in (PACKAGE / package).rglob("*.py"):
        for name in imported(path):
            top, _, rest = name.partition(".")
            if top == "sim":
                layer = "sim"
            elif top == "companion" and name not in LEAVES and rest:
                layer = rest.split(".")[0]
            else:
                continue
            if layer not in ALLOWED[package]:
                wrong[str(path.relative_to(PACKAGE))] = name
    assert wrong == {}


def test_the_leaves_import_nothing_above_the_core() -> None:
    for leaf in LEAVES:
        path = PACKAGE / f"{leaf.rsplit('.', 1)[1]}.py"
        assert all(
            not n.startswith(("companion.shell", "companion.study", "companion.cli", "sim"))
            for n in imported(path)
        )
