"""Async helpers for the integration tests: wait on events and streams with timeouts."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any, TypeVar

import mavsdk
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

T = TypeVar("T")

mavsdk.log_subscribe(lambda *args: True)  # keep MAVSDK's coloured log out of the test output


def run(coro: Awaitable[T], timeout: float = 60.0) -> T:
    """Run ``coro`` in a fresh event loop, failing it after ``timeout`` seconds."""

    async def bounded() -> T:
        async with asyncio.timeout(timeout):
            return await coro

    return asyncio.run(bounded())


async def first(stream: AsyncIterator[T], predicate: Callable[[T], bool], timeout: float) -> T:
    """The first item of ``stream`` that satisfies ``predicate``, within ``timeout`` seconds."""
    async with asyncio.timeout(timeout):
        async for item in stream:
            if predicate(item):
                return item
    raise AssertionError("stream ended")


async def condition(predicate: Callable[[], bool], timeout: float, every: float = 0.01) -> None:
    """Wait until ``predicate()`` holds (state owned by this process), within ``timeout``."""
    async with asyncio.timeout(timeout):
        while not predicate():
            await asyncio.sleep(every)


class Drone:
    """The real MAVSDK 4 connected to instance ``i`` of the simulator (udpin on 14540+i)."""

    def __init__(self, system: Any) -> None:
        self.system = system
        self.telemetry = TelemetryAsync(system)
        self.action = ActionAsync(system)
        self.offboard = OffboardAsync(system)


@contextlib.asynccontextmanager
async def drone(instance: int) -> AsyncIterator[Drone]:
    config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
    async with Mavsdk(config) as client:
        await client.add_any_connection(f"udpin://127.0.0.1:{14540 + instance}")
        system = await client.first_autopilot(timeout_s=10.0)
        assert system is not None, f"no autopilot heard on 14540+{instance}"
        yield Drone(system)
