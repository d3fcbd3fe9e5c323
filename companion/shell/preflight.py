"""What a config needs from this machine, checked before anything starts: the same check for
``companion check-config`` and ``companion run``, so a file that passes one starts the other.

The schema (pydantic) has already said that every value is well-formed; here the ports the
daemon will listen on must be free. One line per problem, naming the key.
"""

from __future__ import annotations

import re
import socket
from pathlib import Path

from companion.errors import ConfigError
from companion.shell.config import MAVLINK_URL, CompanionConfig, load

LISTENING = re.compile(r"^(tcp|tls)/(?P<host>[^:]+|\[[^\]]+\]):(?P<port>\d+)$")


def _free(kind: int, host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, kind) as s:
        try:
            s.bind((host.strip("[]"), port))
        except OSError:
            return False
    return True


def check_machine(config: CompanionConfig) -> None:
    """:class:`ConfigError` naming the first listening port that is taken."""
    z = config.zenoh
    for endpoint in z.listen if z.mode != "client" else []:
        m = LISTENING.match(endpoint)
        if m and int(m["port"]) and not _free(socket.SOCK_STREAM, m["host"], int(m["port"])):
            raise ConfigError(f"zenoh.listen: {endpoint} is in use (another daemon or router?)")
    m = MAVLINK_URL.match(config.mavlink.url)
    if m and m["net"] == "udpin" and not _free(socket.SOCK_DGRAM, m["host"], int(m["port"])):
        raise ConfigError(
            f"mavlink.url: UDP port {m['port']} is in use (another companion or a GCS on it?)"
        )
    v = config.view
    if v.enabled and v.port and not _free(socket.SOCK_STREAM, "127.0.0.1", v.port):
        raise ConfigError(
            f"view.port: {v.port} is in use on 127.0.0.1 (another live view? port = 0 takes any)"
        )


def load_checked(path: Path, view: bool = False) -> CompanionConfig:
    """The config at ``path``, read, validated and checked against this machine: what both
    ``check-config`` and ``run`` do before anything else. ``view`` turns the live view on."""
    config = load(path)
    if view:
        config = config.model_copy(
            update={"view": config.view.model_copy(update={"enabled": True})}
        )
    check_machine(config)
    return config
