"""The hand-off from zenoh's threads: bounded, oldest dropped and counted, one wake-up a burst."""

from __future__ import annotations

import asyncio
import threading

from companion.shell.zenoh_link import Inbox, Item
from tests.aio import condition, run


def test_a_burst_from_another_thread_arrives_in_one_batch_with_the_oldest_dropped() -> None:
    async def burst() -> None:
        batches: list[list[Item]] = []
        inbox = Inbox(asyncio.get_running_loop(), 3, batches.append)
        pushed = threading.Thread(
            target=lambda: [inbox.push((f"k/{i}", b"x", float(i), None)) for i in range(5)]
        )
        pushed.start()  # the loop is not drained until this coroutine yields
        pushed.join()
        await condition(lambda: bool(batches), 2)
        assert [key for key, *_ in batches[0]] == ["k/2", "k/3", "k/4"]
        assert inbox.dropped == 2
        assert len(batches) == 1

    run(burst(), timeout=10)


def test_a_push_after_the_loop_closed_is_ignored() -> None:
    loop = asyncio.new_event_loop()
    inbox = Inbox(loop, 4, lambda batch: None)
    loop.close()
    inbox.push(("k", b"x", 0.0, None))  # must not raise on zenoh's thread
    assert inbox.dropped == 0
