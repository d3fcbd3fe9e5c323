"""Opening a Zenoh session from typed config (docs/zenoh.md, zenoh-python 1.10).

Peer on loopback by default, with explicit endpoints and multicast scouting and gossip off, so
nothing is announced or listened for beyond what the config names. Client of a router, or a
router itself, by ``mode``. TLS (mutual when a certificate and key are given) and user/password
authentication come from files the config names; with TLS configured every endpoint must be
``tls/``, so nothing listens or connects in plain text.

With authentication on, the session enforces Zenoh's access control (default deny), generated
from an :class:`AccessPolicy`: each commander may put only on ``cmd/<its name>/*``, each sensor
only on ``obstacles/<its name>`` (and its liveliness token there), every known identity may read
the outputs; identities are matched by certificate common name (mutual TLS) or user name.
Measured on zenoh 1.10 in peer and router mode alike (docs/security.md).
"""

from __future__ import annotations

import json
import re
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import zenoh
from pydantic import Field, field_validator, model_validator

from companion.core.section import Section

ENDPOINT_PATTERN = r"^(tcp|udp|tls|quic|unixsock-stream)/.+"
READ_MESSAGES = ["declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"]


class ZenohConfig(Section):
    """Where the session listens, what it connects to, and how it proves who it is."""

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
    tls_root_ca: Path | None = Field(None, description="CA certificate of the peers [PEM file]")
    tls_certificate: Path | None = Field(None, description="own certificate, mutual TLS [PEM]")
    tls_private_key: Path | None = Field(None, description="own private key, mutual TLS [PEM]")
    user: str | None = Field(None, description="user name for user/password authentication")
    password_file: Path | None = Field(None, description="file holding the password (one line)")
    users_file: Path | None = Field(None, description="router: 'user:password' lines it accepts")
    readers: list[str] = Field(
        default_factory=list,
        description="who else may read status, state and tracks (commanders and sensors may)",
    )
    relays: list[str] = Field(
        default_factory=list,
        description="identities of routers in between: trusted to relay every allowed message",
    )

    @field_validator("connect", "listen")
    @classmethod
    def _endpoints(cls, endpoints: list[str]) -> list[str]:
        for endpoint in endpoints:
            if not re.match(ENDPOINT_PATTERN, endpoint):
                raise ValueError(
                    f"{endpoint!r} is not a Zenoh endpoint: write proto/host:port, "
                    "e.g. tcp/127.0.0.1:7447"
                )
        return endpoints

    @model_validator(mode="after")
    def _pairs(self) -> ZenohConfig:
        if (self.tls_certificate is None) != (self.tls_private_key is None):
            raise ValueError("tls_certificate and tls_private_key go together (mutual TLS)")
        if (self.user is None) != (self.password_file is None):
            raise ValueError("user and password_file go together")
        for path in (
            self.tls_root_ca,
            self.tls_certificate,
            self.tls_private_key,
            self.password_file,
            self.users_file,
        ):
            if path is not None and not path.is_file():
                raise ValueError(f"{path} does not exist")
        if self.tls_root_ca or self.tls_certificate:
            listening = self.listen if self.mode != "client" else []
            plain = [e for e in self.connect + listening if not e.startswith("tls/")]
            if plain:
                raise ValueError(
                    f"zenoh: TLS is configured, so every endpoint must be tls/...: {plain[0]!r}"
                )
        return self

    @property
    def authenticates(self) -> str | None:
        """How peers prove who they are: ``cert`` (mutual TLS), ``user``, or None."""
        if self.tls_certificate is not None:
            return "cert"
        if self.users_file is not None:
            return "user"
        return None

    def json5(self, policy: AccessPolicy | None = None) -> str:
        """The zenoh configuration document (JSON is valid JSON5); ``policy`` is enforced when
        peers authenticate."""
        connect: dict[str, object] = {
            "endpoints": self.connect,
            # A client waits for its router. A peer tries for 100 ms, then keeps retrying in the
            # background: with 0 (no wait) zenoh 1.10 never retries, and a peer started before
            # its endpoint stays alone for good (issue 17, finding 10).
            "timeout_ms": -1 if self.mode == "client" else 100,
            "exit_on_failure": False,
            # Reconnect within ~100 ms of a router coming back (ZENOH.md: default ~1.5 s).
            "retry": {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5},
        }
        document: dict[str, object] = {
            "mode": self.mode,
            "connect": connect,
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}, "delay": 0},
        }
        if self.mode != "client":
            document["listen"] = {"endpoints": self.listen}
        transport: dict[str, dict[str, object]] = {
            # Our own payloads are small (the largest, a status with many sources, ~3 kB) and go
            # by copy: zenoh would otherwise make a 16 MB shared-memory pool on the first of 3 kB
            # or more, mid-flight (the soak's memory step). Others' shared memory is still read.
            "shared_memory": {"transport_optimization": {"enabled": False}},
        }
        if self.tls_root_ca or self.tls_certificate:
            tls: dict[str, object] = {}
            if self.tls_root_ca:
                tls["root_ca_certificate"] = str(self.tls_root_ca)
            if self.tls_certificate and self.tls_private_key:
                tls |= {
                    "enable_mtls": True,
                    "connect_certificate": str(self.tls_certificate),
                    "connect_private_key": str(self.tls_private_key),
                    "listen_certificate": str(self.tls_certificate),
                    "listen_private_key": str(self.tls_private_key),
                }
            transport["link"] = {"tls": tls}
        usrpwd: dict[str, str] = {}
        if self.user and self.password_file:
            usrpwd |= {
                "user": self.user,
                "password": self.password_file.read_text(encoding="utf-8").strip(),
            }
        if self.users_file:
            usrpwd["dictionary_file"] = str(self.users_file)
        if usrpwd:
            transport["auth"] = {"usrpwd": usrpwd}
        if transport:
            document["transport"] = transport
        if policy is not None and self.authenticates is not None:
            document["access_control"] = policy.rules(self.authenticates)
        return json.dumps(document)


@dataclass(frozen=True)
class AccessPolicy:
    """Who may do what on one vehicle's keys (``<prefix>/<vehicle>/...``)."""

    vehicle_key: str
    commanders: tuple[str, ...]
    sensors: tuple[str, ...]
    readers: tuple[str, ...] = ()
    relays: tuple[str, ...] = ()
    ros: tuple[tuple[str, str], ...] = ()
    """``(sensor, key)``: ROS 2 topics outside the vehicle's keys, each put by its sensor."""
    fleet: tuple[str, tuple[str, ...]] | None = None
    """``(prefix, members)``: in a fleet, each member may put only its own state
    (``<prefix>/cell/*/*/<member>/state``) and liveliness (``<prefix>/<member>/alive``)."""

    def rules(self, match_by: str) -> dict[str, Any]:
        """Zenoh's ``access_control`` section, default deny; ``match_by`` ``cert`` or ``user``."""
        v = self.vehicle_key
        attribute = "cert_common_names" if match_by == "cert" else "usernames"
        ros_names = [name for name, _ in self.ros]
        prefix, members = self.fleet or ("", ())
        everyone = sorted(
            {*self.commanders, *self.sensors, *self.readers, *self.relays, *ros_names, *members}
        )
        cells = [f"{prefix}/cell/**", f"{prefix}/*/alive"] if self.fleet else []

        def rule(rule_id: str, flow: str, messages: list[str], keys: list[str]) -> dict[str, Any]:
            return {
                "id": rule_id,
                "messages": messages,
                "flows": [flow],
                "permission": "allow",
                "key_exprs": keys,
            }

        rules = [
            rule(
                "read",
                "ingress",
                [
                    "declare_subscriber",
                    "query",
                    "declare_liveliness_subscriber",
                    "liveliness_query",
                ],
                [f"{v}/status", f"{v}/tracks", f"{v}/alive", *cells],
            ),
            rule(
                "outputs",
                "egress",
                [
                    "put",
                    "reply",
                    "liveliness_token",
                    "declare_subscriber",
                    "declare_queryable",
                    "declare_liveliness_subscriber",
                ],
                [f"{v}/**", *(key for _, key in self.ros), *cells],
            ),
        ]
        subjects = [{"id": f"id-{name}", attribute: [name]} for name in everyone]
        policies = [{"rules": ["read", "outputs"], "subjects": [f"id-{n}" for n in everyone]}]
        for name in everyone:
            relay = name in self.relays
            keys = [f"{v}/cmd/{c}/*" for c in self.commanders if relay or c == name]
            keys += [f"{v}/obstacles/{s}" for s in self.sensors if relay or s == name]
            keys += [key for sensor, key in self.ros if relay or sensor == name]
            keys += [
                key
                for m in members
                if relay or m == name
                for key in (f"{prefix}/cell/*/*/{m}/state", f"{prefix}/{m}/alive")
            ]
            if keys:
                rules.append(rule(f"put-{name}", "ingress", ["put", "liveliness_token"], keys))
                policies.append({"rules": [f"put-{name}"], "subjects": [f"id-{name}"]})
        return {
            "enabled": True,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        }


def open_session(config: ZenohConfig, policy: AccessPolicy | None = None) -> zenoh.Session:
    """Open a session (blocks until connected when a client)."""
    return zenoh.open(zenoh.Config.from_json5(config.json5(policy)))


def free_local_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now (for a listener started next)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def loopback(port: int) -> str:
    """The Zenoh endpoint of ``port`` on 127.0.0.1 (TCP): loopback only, as everything here."""
    return f"tcp/127.0.0.1:{port}"
