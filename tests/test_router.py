"""``companion router`` on loopback: clients meet through it, routers mesh, and a client that
names two routers goes on hearing through the second when the first is killed."""

from __future__ import annotations

import queue
import signal
import threading
from pathlib import Path

import zenoh

from companion.shell.zenoh_session import ZenohConfig, free_local_port, loopback
from sim.fleet_realtime import router
from tests.zenoh_helpers import session


def received(s: zenoh.Session, key: str) -> queue.Queue[bytes]:
    inbox: queue.Queue[bytes] = queue.Queue()
    s.declare_subscriber(key, lambda sample: inbox.put(sample.payload.to_bytes()))
    return inbox


def keep_putting(s: zenoh.Session, key: str, stop: threading.Event) -> threading.Thread:
    def put() -> None:
        while not stop.wait(0.05):  # a publisher's period
            s.put(key, b"state")

    thread = threading.Thread(target=put, daemon=True)
    thread.start()
    return thread


def test_vehicles_meet_through_meshed_routers_and_fail_over_to_the_second(tmp_path: Path) -> None:
    first, second = free_local_port(), free_local_port()
    with (
        router(first, [], tmp_path / "1.log") as killed,
        router(second, [first], tmp_path / "2.log"),
    ):
        both = ZenohConfig(mode="client", connect=[loopback(first), loopback(second)])
        only_second = ZenohConfig(mode="client", connect=[loopback(second)])
        with session(both) as vehicle, session(only_second) as neighbour:
            inbox = received(vehicle, "fleet/cell/**")
            stop = threading.Event()
            putter = keep_putting(neighbour, "fleet/cell/0/0/b/state", stop)
            try:
                assert inbox.get(timeout=10) == b"state"  # across the mesh (or directly)
                killed.send_signal(signal.SIGTERM)
                assert killed.wait(10) == 0
                while not inbox.empty():
                    inbox.get_nowait()
                assert inbox.get(timeout=15) == b"state", "heard again through the second"
            finally:
                stop.set()
                putter.join(5)
