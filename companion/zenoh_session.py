"""Opening a Zenoh session from typed config (../shared/design/ZENOH.md, zenoh-python 1.10).

Peer on loopback by default, with explicit endpoints and multicast scouting off, so nothing is
announced or listened for beyond what the config names.
"""

from __future__ import annotations

import json
from typing import Literal

import zenoh
from pydantic import Field, field_validator

from companion.config import Section

ENDPOINT_PATTERN = r"^(tcp|udp|tls|quic|unixsock-stream)/.+"


class ZenohConfig(Section):
    """Where the session listens and what it connects to."""

    mode: Literal["peer", "client", "router"] = Field(
        "peer", description="peer (no infrastructure), client of a router, or a router itself"
    )
    connect: list[str] = Field(
        default_factory=list, description="endpoints to connect to, e.g. tcp/127.0.0.1:7447"
    )
    listen: list[str] = Field(
        default_factory=lambda: ["tcp/127.0.0.1:0"],
        description="endpoints to listen on (port 0: any free port) [peer, router]",
    )

    @field_validator("connect", "listen")
    @classmethod
    def _endpoints(cls, endpoints: list[str]) -> list[str]:
        import re

        for endpoint in endpoints:
            if not re.match(ENDPOINT_PATTERN, endpoint):
                raise ValueError(
                    f"{endpoint!r} is not a Zenoh endpoint: write proto/host:port, "
                    "e.g. tcp/127.0.0.1:7447"
                )
        return endpoints

    def json5(self) -> str:
        """The zenoh configuration document."""
        document: dict[str, object] = {
            "mode": self.mode,
            "connect": {
                "endpoints": self.connect,
                "timeout_ms": -1 if self.mode == "client" else 0,
            },
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}, "delay": 0},
        }
        if self.mode != "client":
            document["listen"] = {"endpoints": self.listen}
        return json.dumps(document)


def open_session(config: ZenohConfig) -> zenoh.Session:
    """Open a session (blocks until connected when a client)."""
    return zenoh.open(zenoh.Config.from_json5(config.json5()))
