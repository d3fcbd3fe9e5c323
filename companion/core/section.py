"""The base of every configuration section, and checking one: a model per component, every
field with a default, a unit and a doc; a bad value is one line that names the source, the key,
the value and what is allowed.

Sections live beside their components (``NavigatorConfig`` in ``navigator.py``); each package's
``config.py`` gathers its whole configuration (``core``, ``shell``, ``study``).
"""

from __future__ import annotations

from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError

from companion.errors import ConfigError


class Section(BaseModel):
    """Base of every config section: unknown keys, NaN and infinities are refused."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


Model = TypeVar("Model", bound=BaseModel)


def _describe(error: ValidationError, source: str) -> str:
    first = error.errors()[0]
    if not first["loc"]:  # a check across sections: its message says which keys
        return f"{source}: {first['msg'].removeprefix('Value error, ')}"
    key = ".".join(str(part) for part in first["loc"])
    if first["type"] == "extra_forbidden":
        return f"{source}: unknown key '{key}' (check the spelling against configs/)"
    if first["type"] == "missing":
        return f"{source}: missing key '{key}'"
    value: Any = first.get("input")
    return f"{source}: {key} = {value!r}: {first['msg']}"


def validate(model: type[Model], data: dict[str, Any], source: str) -> Model:
    """Build ``model`` from ``data`` or raise :class:`ConfigError` naming ``source`` and the key."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        # one line, whatever the keys or values hold (the fuzzer found a key "\n")
        raise ConfigError(_describe(exc, source).replace("\n", "\\n")) from None
