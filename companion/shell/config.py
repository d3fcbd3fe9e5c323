"""The daemon's configuration: one TOML file, one table per component, environment overrides.

``COMPANION_<SECTION>__<KEY>=value`` overrides ``[section] key`` (the value read as a TOML value,
else as a string), e.g. ``COMPANION_MAVLINK__URL=udpin://0.0.0.0:14541``; nested tables take
one ``__`` per level (``COMPANION_PLANNER__FIELD__P_MAX=4``). A bad value stops start-up with
one line naming the key, the value and what is allowed.
"""

from __future__ import annotations

import copy
import json
import os
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator, model_validator

from companion.core import autopilot_sensors
from companion.core.config import CoreConfig
from companion.core.section import Section, validate
from companion.errors import ConfigError
from companion.shell.zenoh_session import AccessPolicy, ZenohConfig
from companion.tomlfile import read_toml

ENV_PREFIX = "COMPANION_"


MAVLINK_URL = re.compile(
    r"^(?:(?P<net>udpin|udpout|tcpin|tcpout)://(?P<host>[^:/\s]+):(?P<port>\d{1,5})"
    r"|serial://(?P<device>/[^:\s]+)(?::(?P<baud>\d+))?)$"
)


class MavlinkSection(Section):
    """The autopilot link (MAVSDK 4)."""

    url: str = Field("udpin://0.0.0.0:14540", description="MAVSDK connection URL")
    system_id: int = Field(
        1, ge=1, le=255, description="the autopilot's MAVLink system id: no other is flown"
    )
    connect_timeout_s: float = Field(10.0, gt=0, description="wait for the autopilot [s]")
    obstacle_distance_hz: float = Field(
        5.0, ge=0, le=50, description="OBSTACLE_DISTANCE sent this often, 0 never [Hz]"
    )
    statustext: bool = Field(True, description="STATUSTEXT on state changes and refusals")
    sensors: list[autopilot_sensors.Message] = Field(
        ["DISTANCE_SENSOR"],
        description="the flight controller's range sensors taken as evidence: DISTANCE_SENSOR "
        "(rangefinders), OBSTACLE_DISTANCE (a proximity sensor; needs obstacle_distance_hz = 0)",
    )

    @field_validator("url")
    @classmethod
    def _url(cls, url: str) -> str:
        m = MAVLINK_URL.match(url)
        if m is None:
            raise ValueError(
                "not a MAVSDK 4 URL: udpin://HOST:PORT, udpout://HOST:PORT, tcpin://, tcpout://, "
                "or serial:///dev/DEVICE:BAUD"
            )
        if m["port"] is not None and not 1 <= int(m["port"]) <= 65535:
            raise ValueError(f"port {m['port']} is not 1-65535")
        return url

    @model_validator(mode="after")
    def _no_echo(self) -> MavlinkSection:
        if "OBSTACLE_DISTANCE" in self.sensors and self.obstacle_distance_hz > 0:
            raise ValueError(
                "OBSTACLE_DISTANCE in sensors with obstacle_distance_hz > 0: PX4 streams back a "
                "map fused with the companion's own sectors, which would be taken as new "
                "obstacles; set obstacle_distance_hz = 0 or drop OBSTACLE_DISTANCE"
            )
        return self


class ViewSection(Section):
    """The live view: a Foxglove WebSocket on 127.0.0.1 (docs/live-view.md)."""

    enabled: bool = Field(False, description="serve the live view (also: companion run --view)")
    port: int = Field(8765, ge=0, le=65535, description="its port on 127.0.0.1 (0: any free)")
    grid_period_s: float = Field(
        0.5, gt=0, le=60, description="occupancy and potential grids sent every [s]"
    )


class LogSection(Section):
    """Flight logs of `companion run`: an MCAP per run (docs/flight-log.md), rotated."""

    enabled: bool = Field(False, description="write flight logs")
    folder: Path = Field(
        Path("flights"),
        description="where; a relative folder is under systemd's StateDirectory when run by it",
    )
    max_file_mb: float = Field(
        200.0, gt=0, le=100_000, description="a log this large is closed and the next begun [MB]"
    )
    max_total_mb: float = Field(
        2000.0, gt=0, le=1_000_000, description="the oldest logs go beyond this in all [MB]"
    )


class CompanionConfig(CoreConfig):
    """The daemon's file: the core's sections and the links to the autopilot and the network."""

    mavlink: MavlinkSection = MavlinkSection()
    zenoh: ZenohConfig = ZenohConfig()
    view: ViewSection = ViewSection()
    log: LogSection = LogSection()

    @model_validator(mode="after")
    def _sensors_named_when_authenticated(self) -> CompanionConfig:
        if self.zenoh.authenticates and not self.ingest.sources:
            raise ValueError(
                "zenoh authenticates peers, so access control needs the sensors by name: "
                'set [ingest] sources = ["lidar", ...] (their certificate or user names)'
            )
        if self.zenoh.authenticates and self.fleet.enabled and not self.fleet.members:
            raise ValueError(
                "zenoh authenticates peers, so the fleet needs its vehicles by name: set "
                '[fleet] members = ["drone1", ...] (their ids: certificate or user names)'
            )
        return self

    def access_policy(self) -> AccessPolicy:
        """Who may do what on this vehicle's keys, for Zenoh's access control."""
        z = self.zenoh
        return AccessPolicy(
            f"{self.vehicle.prefix}/{self.vehicle.id}",
            tuple(self.command.commanders),
            tuple(self.ingest.sources),
            tuple(z.readers),
            tuple(z.relays),
            tuple((s.name, self.ros.key(s)) for s in self.ros.sensors),
            (self.vehicle.prefix, tuple(self.fleet.members)) if self.fleet.enabled else None,
        )


def _env_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def with_environment(data: dict[str, Any], environ: Mapping[str, str]) -> dict[str, Any]:
    """``data`` with every ``COMPANION_<SECTION>__<KEY>`` variable applied (``__`` per level)."""
    out = copy.deepcopy(data)
    for name, value in environ.items():
        if not name.startswith(ENV_PREFIX) or "__" not in name:
            continue
        *tables, key = name[len(ENV_PREFIX) :].lower().split("__")
        table = out
        for depth, part in enumerate(tables):
            table = table.setdefault(part, {})
            if not isinstance(table, dict):
                raise ConfigError(f"{name}: [{'.'.join(tables[: depth + 1])}] is not a table")
        table[key] = _env_value(value)
    return out


SECRET_KEYS = ("tls_root_ca", "tls_certificate", "tls_private_key", "password_file", "users_file")
"""``[zenoh]`` keys naming files a service reads from systemd's credentials (LoadCredential)."""


def load(path: Path, environ: Mapping[str, str] | None = None) -> CompanionConfig:
    """Read, override from the environment, take secrets from systemd's credentials, check."""
    environ = os.environ if environ is None else environ
    merged = with_credentials(with_environment(read_toml(path), environ), environ)
    return validate(CompanionConfig, merged, str(path))


def with_credentials(data: dict[str, Any], environ: Mapping[str, str]) -> dict[str, Any]:
    """Under systemd with ``LoadCredential=NAME:FILE`` (``$CREDENTIALS_DIRECTORY`` set), a secret
    file the config names is read from the credential of the same file name: the service's user
    cannot read the root-only original, and the copy lives in memory only the service sees."""
    folder = environ.get("CREDENTIALS_DIRECTORY")
    zenoh = data.get("zenoh")
    if not folder or not isinstance(zenoh, dict):
        return data
    out = copy.deepcopy(data)
    for key in SECRET_KEYS:
        if isinstance(zenoh.get(key), str):
            credential = Path(folder) / Path(zenoh[key]).name
            if credential.is_file():
                out["zenoh"][key] = str(credential)
    return out


HEADER = """\
# The companion daemon's configuration: every key with its default, unit and meaning.
# `companion check-config FILE` validates a file; COMPANION_<SECTION>__<KEY>=value overrides
# a key from the environment (e.g. COMPANION_MAVLINK__URL=udpin://0.0.0.0:14541).
# This file is the defaults, for a real PX4 (SITL or hardware) on udpin://0.0.0.0:14540;
# configs/sim.toml is what the simulator needs on top. Delete a line to keep its default.
# Written by `companion check-config --defaults`.
"""


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str | Path):
        return json.dumps(str(value))
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Section):  # an inline table: [ros] sensors = [{name = ..., ...}]
        fields = value.model_dump(exclude_defaults=True)
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in fields.items()) + "}"
    return repr(value)


def _tables(model: Section, name: str) -> list[str]:
    """``[name]`` with a comment per key from its description, then its sub-tables."""
    doc = (type(model).__doc__ or "").strip().splitlines()[0]
    lines = ["", f"# {doc}", f"[{name}]"]
    nested: list[str] = []
    for key, info in type(model).model_fields.items():
        value = getattr(model, key)
        if isinstance(value, Section):
            nested += _tables(value, f"{name}.{key}")
            continue
        lines.append(f"# {info.description}")
        shown = _toml_value(value) if value is not None else None
        lines.append(f"{key} = {shown}" if shown is not None else f"# {key} = (not set)")
    return lines + nested


def as_toml(config: CompanionConfig) -> str:
    """``config`` as a TOML file a person can read (and :func:`load` reads back)."""
    lines: list[str] = []
    for name in SECTION_ORDER:
        lines += _tables(getattr(config, name), name)
    return "\n".join(lines) + "\n"


def documented_defaults() -> str:
    """The daemon's whole configuration at its defaults, as a TOML file a person can read."""
    return HEADER + as_toml(CompanionConfig())


SECTION_ORDER = (
    "vehicle",
    "mavlink",
    "zenoh",
    "control",
    "grid",
    "navigator",
    "governor",
    "staleness",
    "geofence",
    "ingest",
    "ros",
    "tracker",
    "planner",
    "mission",
    "command",
    "fleet",
    "view",
    "log",
)
