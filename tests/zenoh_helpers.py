"""Real Zenoh sessions on 127.0.0.1 for the integration tests."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import zenoh

from companion.shell.zenoh_session import ZenohConfig, loopback, open_session


def router_config(port: int) -> ZenohConfig:
    return ZenohConfig(mode="router", listen=[loopback(port)])


def client_config(port: int) -> ZenohConfig:
    return ZenohConfig(mode="client", connect=[loopback(port)])


@contextmanager
def session(config: ZenohConfig) -> Iterator[zenoh.Session]:
    s = open_session(config)
    try:
        yield s
    finally:
        s.close()
