"""Real Zenoh sessions on 127.0.0.1 for the integration tests."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import zenoh

from companion.shell.zenoh_session import ZenohConfig, open_session


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def router_config(port: int) -> ZenohConfig:
    return ZenohConfig(mode="router", listen=[endpoint(port)])


def client_config(port: int) -> ZenohConfig:
    return ZenohConfig(mode="client", connect=[endpoint(port)])


@contextmanager
def session(config: ZenohConfig) -> Iterator[zenoh.Session]:
    s = open_session(config)
    try:
        yield s
    finally:
        s.close()
