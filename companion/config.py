"""Typed configuration: one model per component, every field with a default, a unit and a doc.

A TOML file holds one table per component (``[field]``, ``[descent]``, ...). Loading checks every
value and fails with one line that names the file, the key, the value and what is allowed.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError


class Section(BaseModel):
    """Base of every config section: unknown keys, NaN and infinities are refused."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class FieldConfig(Section):
    """Constants of the paper's potential field (ERRATA.md)."""

    attraction_gain: float = Field(
        1.0, gt=0, description="C: attractive potential per cell of distance to the goal [1/cell]"
    )
    p_max: float = Field(
        3.0,
        gt=0,
        description=(
            "repulsive potential on an obstacle cell, p_max [potential]; above 1.5 * sqrt(2) * C "
            "an obstacle is always a local peak of P, and larger values lengthen detours"
        ),
    )
    delta: float = Field(
        0.2, gt=0, description="delta of the boundary term P_HA = 1/(delta + sum) [potential^-1]"
    )
    obstacle_side: float = Field(
        1.0, gt=0, description="side l of a square obstacle placed by its centre [cells]"
    )


class DescentConfig(Section):
    """Bounds on the descent with virtual-obstacle escapes."""

    max_steps: int = Field(200_000, gt=0, description="moves before the descent gives up [steps]")
    max_virtual_obstacles: int = Field(
        50_000, ge=0, description="virtual obstacles placed before the descent gives up [cells]"
    )


class FloydConfig(Section):
    """Floyd-Warshall's size guard: its time grows as cells^3 and its memory as cells^2."""

    max_cells: int = Field(
        2048, gt=0, description="largest grid (width x height) it accepts [cells]; ~3 s at 2048"
    )


class GeneticConfig(Section):
    """The genetic algorithm over waypoint paths; seeded, so a run repeats exactly."""

    seed: int = Field(0, ge=0, description="random seed [-]")
    population: int = Field(40, ge=4, description="individuals per generation [-]")
    generations: int = Field(100, ge=1, description="generations evolved [-]")
    waypoints: int = Field(6, ge=1, description="largest number of waypoints of a path [-]")
    crossover_rate: float = Field(
        0.8, ge=0, le=1, description="probability two parents exchange tails [-]"
    )
    mutation_rate: float = Field(
        0.3, ge=0, le=1, description="probability of each mutation of a child [-]"
    )
    collision_penalty: float = Field(
        1000.0, gt=0, description="fitness cost of one blocked cell on a path [cells]"
    )
    tournament: int = Field(3, ge=2, description="individuals drawn per selection [-]")
    elite: int = Field(2, ge=0, description="best individuals copied unchanged [-]")


class PlannerConfig(Section):
    """Everything ``companion plan`` needs, one section per planner."""

    field: FieldConfig = FieldConfig()
    descent: DescentConfig = DescentConfig()
    floyd: FloydConfig = FloydConfig()
    ga: GeneticConfig = GeneticConfig()


class ConfigError(ValueError):
    """A configuration that cannot be used; the message is one line a user can act on."""


Model = TypeVar("Model", bound=BaseModel)


def _describe(error: ValidationError, source: str) -> str:
    first = error.errors()[0]
    key = ".".join(str(part) for part in first["loc"]) or "(top level)"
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
        raise ConfigError(_describe(exc, source)) from None


def read_toml(path: Path, error: type[ConfigError] = ConfigError) -> dict[str, Any]:
    """The tables of a TOML file, or ``error`` with one line saying why it cannot be read."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None


def load_toml(model: type[Model], path: Path) -> Model:
    """Read a TOML file into ``model``."""
    return validate(model, read_toml(path), str(path))
