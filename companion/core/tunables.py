"""The navigator's and governor's tunables as MAVLink parameters a ground station sets in flight.

Names of at most 16 characters (MAVLink's ``param_id``), ``CA_`` for companion avoidance, as
ArduPilot's avoidance has its ``OA_``. A new value is checked by the same rules as the config
file (the whole config validated with it: ranges and cross-checks alike); a refused value leaves
the old one in force and says why.
"""

from __future__ import annotations

from typing import TypeVar

from companion.core.config import CoreConfig
from companion.core.section import validate
from companion.errors import ConfigError

TUNABLES: dict[str, tuple[str, str]] = {
    "CA_CRUISE_SPD": ("navigator", "cruise_speed_mps"),
    "CA_LOOKAHEAD": ("navigator", "lookahead_m"),
    "CA_CARROT": ("navigator", "carrot_m"),
    "CA_MAX_SPD": ("governor", "max_speed_mps"),
    "CA_MAX_ACC": ("governor", "max_accel_mps2"),
}
"""Parameter name -> ``(section, key)`` of the config it sets."""

Config = TypeVar("Config", bound=CoreConfig)


def values(config: CoreConfig) -> dict[str, float]:
    """Every tunable's value in force."""
    return {
        name: float(getattr(getattr(config, section), key))
        for name, (section, key) in TUNABLES.items()
    }


def tuned(config: Config, name: str, value: float) -> Config:
    """``config`` with parameter ``name`` set to ``value``; :class:`ConfigError` (one line naming
    the key and what is allowed) if the config's rules refuse it or the name is not a tunable."""
    if name not in TUNABLES:
        raise ConfigError(f"{name} is not a parameter: {', '.join(TUNABLES)}")
    section, key = TUNABLES[name]
    data = config.model_dump()
    data[section][key] = value
    return validate(type(config), data, f"parameter {name}")
