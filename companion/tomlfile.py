"""Reading TOML files into typed models; every failure is one line naming the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from companion.core.section import Model, validate
from companion.errors import ConfigError
from companion.textfile import read_bounded

MAX_TOML_BYTES = 1 << 20
"""A config or scenario is a page of text; a megabyte is far beyond any real one."""


def read_toml(path: Path, error: type[ConfigError] = ConfigError) -> dict[str, Any]:
    """The tables of a TOML file, or ``error`` with one line saying why it cannot be read."""
    try:
        return tomllib.loads(read_bounded(path, MAX_TOML_BYTES, error).decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None


def load_toml(model: type[Model], path: Path) -> Model:
    """Read a TOML file into ``model``."""
    return validate(model, read_toml(path), str(path))
