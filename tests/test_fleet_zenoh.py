"""The daemon in a fleet over real Zenoh (127.0.0.1): it publishes its state on its cell's key,
hears a neighbour on the cells around it, follows them as it moves, and notices a neighbour's
liveliness end."""

from __future__ import annotations

import asyncio
import contextlib
import json
from pathlib import Path

import numpy as np
import zenoh

from companion.core.fleet import neighbourhood
from companion.shell.certificates import identity, make_authority
from companion.shell.config import CompanionConfig
from companion.shell.daemon import Daemon
from companion.shell.zenoh_link import ZenohLink
from companion.shell.zenoh_session import ZenohConfig, free_local_port, open_session
from tests.aio import condition, run
from tests.fakes import FakeVehicle
from tests.test_security import daemon_config, query_status
from tests.zenoh_helpers import client_config, router_config, session


def neighbour_state(position: tuple[float, float], vehicle: str = "b") -> bytes:
    n, e = position
    return json.dumps(
        {
            "schema": "companion.fleet_state/1",
            "vehicle": vehicle,
            "position_m": [n, e],
            "velocity_mps": [0.0, 0.0],
            "radius_m": 0.4,
            "uncertainty_m": 0.1,
            "state": "navigating",
            "intent": [[0.0, n, e]],
        }
    ).encode()


def test_a_daemon_publishes_on_its_cell_hears_its_neighbours_and_follows_them_as_it_moves() -> None:
    port = free_local_port()
    config = CompanionConfig.model_validate(
        {"vehicle": {"id": "c"}, "fleet": {"enabled": True, "period_s": 0.05}}
    )

    async def main() -> None:
        with session(router_config(port)), session(client_config(port)) as other:
            heard: list[str] = []
            watcher = other.declare_subscriber(
                "fleet/cell/**", lambda s: heard.append(str(s.key_expr))
            )
            daemon, vehicle = Daemon(config), FakeVehicle()
            link = await ZenohLink.open(client_config(port), daemon.keys)
            task = asyncio.create_task(daemon.run(vehicle, link))
            token = other.liveliness().declare_token("fleet/b/alive")
            try:
                await condition(lambda: "fleet/cell/0/0/c/state" in heard, 10.0)
                await condition(lambda: daemon.listening[0] == neighbourhood("fleet", (0, 0)), 5)
                fleet = daemon.core.fleet
                assert fleet is not None
                for _ in range(100):
                    other.put("fleet/cell/0/0/b/state", neighbour_state((5.0, 0.0)))
                    if "b" in fleet.neighbours:
                        break
                    await asyncio.sleep(0.05)  # a neighbour's period, not a wait for a result
                assert "b" in fleet.neighbours
                vehicle.set(position=np.array([95.0, 0.0, -5.0]))  # three cells north
                await condition(lambda: "fleet/cell/3/0/c/state" in heard, 5.0)
                await condition(lambda: daemon.listening[0] == neighbourhood("fleet", (3, 0)), 5)
                received = fleet.received
                other.put("fleet/cell/0/0/b/state", neighbour_state((5.0, 0.0)))
                other.put("fleet/cell/3/0/b/state", neighbour_state((92.0, 0.0)))
                # in order from one session: had (0, 0) been heard, it would have come first
                await condition(lambda: fleet.neighbours["b"].state.position_m[0] == 92.0, 5.0)
                assert fleet.received == received + 1, "cell (0, 0) is no longer listened to"
                token.undeclare()
                await condition(lambda: not fleet.neighbours["b"].alive, 5.0)
            finally:
                with contextlib.suppress(zenoh.ZError):
                    token.undeclare()
                watcher.undeclare()
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
                await link.close()

    run(main(), timeout=40)


def test_a_client_whose_router_goes_is_isolated_and_holds_until_one_is_back() -> None:
    """The router closed: Zenoh drops it from the client's session, the core is told, holds
    and says ``fleet_isolated``; a router back on the same port, and it is not isolated."""
    port = free_local_port()
    config = CompanionConfig.model_validate({"vehicle": {"id": "c"}, "fleet": {"enabled": True}})

    async def main() -> None:
        with contextlib.ExitStack() as router:
            router.enter_context(session(router_config(port)))
            daemon = Daemon(config)
            link = await ZenohLink.open(client_config(port), daemon.keys)
            ready = asyncio.Event()
            task = asyncio.create_task(daemon.run(FakeVehicle(), link, ready))
            try:
                await asyncio.wait_for(ready.wait(), 10.0)
                fleet = daemon.core.fleet
                assert fleet is not None
                await condition(lambda: len(daemon.stats.ticks) > 5, 5.0)
                assert link.reachable
                assert not fleet.isolated
                router.close()
                await condition(lambda: fleet.isolated, 10.0)
                assert not link.reachable
                assert fleet.holding  # `when_isolated = "hold"`, the default
                with session(router_config(port)):
                    await condition(lambda: not fleet.isolated, 10.0)
            finally:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
                await link.close()

    run(main(), timeout=40)


def test_with_access_control_a_member_puts_only_its_own_state_and_no_one_else_any(
    tmp_path: Path,
) -> None:
    certs = tmp_path / "certs"
    make_authority(certs, ["companion", "lidar", "b", "x"])
    port = free_local_port()
    base = daemon_config(certs, port).model_dump(mode="json", exclude_defaults=True)
    base["zenoh"]["readers"] = ["x"]  # known, may read: not a member, may put no state
    config = CompanionConfig.model_validate(base | {"fleet": {"enabled": True, "members": ["b"]}})
    policy = config.access_policy()

    def tls(name: str) -> ZenohConfig:
        me = identity(certs, name)
        return ZenohConfig(
            mode="client",
            connect=[f"tls/127.0.0.1:{port}"],
            listen=[],
            tls_root_ca=certs / "ca.pem",
            tls_certificate=me.certificate,
            tls_private_key=me.private_key,
        )

    async def main() -> None:
        daemon = Daemon(config)
        bus = await ZenohLink.open(config.zenoh, daemon.keys, daemon.clock, policy)
        ready = asyncio.Event()
        task = asyncio.create_task(daemon.run(FakeVehicle(), bus, ready))
        await asyncio.wait_for(ready.wait(), 10.0)
        member, stranger = open_session(tls("b")), open_session(tls("x"))
        loop = asyncio.get_running_loop()
        try:
            fleet = daemon.core.fleet
            assert fleet is not None
            stranger.put("fleet/cell/0/0/x/state", neighbour_state((5.0, 0.0), "x"))
            assert await loop.run_in_executor(None, query_status, stranger) is not None
            member.put("fleet/cell/0/0/x/state", neighbour_state((6.0, 0.0), "x"))  # posing
            for _ in range(100):
                member.put("fleet/cell/0/0/b/state", neighbour_state((7.0, 0.0)))
                if "b" in fleet.neighbours:
                    break
                await asyncio.sleep(0.05)  # a neighbour's period, not a wait for a result
            assert list(fleet.neighbours) == ["b"]
            assert fleet.rejected == {}, "refused by Zenoh, never delivered"
        finally:
            member.close()
            stranger.close()
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            await bus.close()

    run(main(), timeout=40)
