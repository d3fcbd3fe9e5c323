"""The Zenoh adapter: keys, subscriptions handed into asyncio, liveliness, queries, shutdown.

zenoh-python calls back on its own threads (docs/zenoh.md). A callback only copies
the payload and appends it to a bounded deque; one ``call_soon_threadsafe`` wakes the loop per
burst, so zenoh's receive thread never blocks. When the loop falls behind, the oldest items go
first and are counted. Everything declared is undeclared before the session closes.

Errors: :class:`ZenohError` (here) wraps zenoh's ``ZError`` when a session cannot be opened.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from companion.errors import ZenohError
from companion.shell.ports import Item, Subscription
from companion.shell.zenoh_session import AccessPolicy, ZenohConfig, open_session

PUBLISHERS_KEPT = 32
"""Publishers declared at once: a fleet vehicle's key changes with its cell, and the cells it
left are undeclared, least recently used first."""


@dataclass(frozen=True)
class _Undeclare:
    undeclare: Callable[[], None]


@dataclass(frozen=True)
class Keys:
    """The wire contract's key expressions for one vehicle."""

    prefix: str
    vehicle: str

    def _key(self, *parts: str) -> str:
        return "/".join((self.prefix, self.vehicle, *parts))

    @property
    def obstacles(self) -> str:
        """Every source's reports: ``<prefix>/<vehicle>/obstacles/<source>``."""
        return self._key("obstacles", "*")

    def obstacles_from(self, source: str) -> str:
        return self._key("obstacles", source)

    def topic(self, name: str) -> str:
        """One of this vehicle's outputs: ``<prefix>/<vehicle>/<name>`` (status, tracks)."""
        return self._key(name)

    @property
    def status(self) -> str:
        return self._key("status")

    @property
    def state(self) -> str:
        return self._key("state")

    @property
    def alive(self) -> str:
        return self._key("alive")

    @property
    def commands(self) -> str:
        """Operators' commands: ``<prefix>/<vehicle>/cmd/<principal>/<command>``."""
        return self._key("cmd", "**")

    def command_topic(self, key: str) -> str:
        """A command's key below ``cmd/`` (``gcs/land``)."""
        return key.removeprefix(self._key("cmd", ""))

    @staticmethod
    def last(key: str) -> str:
        return key.rsplit("/", 1)[-1]


def json_encoding(schema: str) -> zenoh.Encoding:
    """``application/json;companion.status/1``: the payload's format and its schema."""
    return zenoh.Encoding.APPLICATION_JSON.with_schema(schema)


class Inbox:
    """A bounded hand-off from zenoh's threads to the event loop, woken once per burst."""

    def __init__(
        self, loop: asyncio.AbstractEventLoop, limit: int, deliver: Callable[[list[Item]], None]
    ) -> None:
        self.loop = loop
        self.items: deque[Item] = deque(maxlen=limit)
        self.deliver = deliver
        self.dropped = 0
        self._lock = threading.Lock()
        self._woken = False

    def push(self, item: Item) -> None:
        """Called on a zenoh thread: never blocks on the loop."""
        with self._lock:
            if len(self.items) == self.items.maxlen:
                self.dropped += 1
            self.items.append(item)
            if self._woken:
                return
            self._woken = True
        with contextlib.suppress(RuntimeError):  # the loop has closed: shutting down
            self.loop.call_soon_threadsafe(self._drain)

    def _drain(self) -> None:
        with self._lock:
            batch = list(self.items)
            self.items.clear()
            self._woken = False
        if batch:
            self.deliver(batch)


class ZenohLink:
    """One session and what it declared."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        loop: asyncio.AbstractEventLoop,
        clock: Callable[[], float] = time.time,
        client: bool = False,
    ) -> None:
        """``clock`` stamps each sample's arrival, in zenoh's thread: the daemon's one clock;
        ``client``: the session is a client, which hears others through a router only."""
        self.session = session
        self.client = client
        self.clock = clock
        self.keys = keys
        self.loop = loop
        self._declared: list[Any] = []
        self._publishers: dict[str, Any] = {}
        self.inboxes: list[Inbox] = []
        self.dropped_before = 0
        """Dropped by inboxes since undeclared."""

    @classmethod
    async def open(
        cls,
        config: ZenohConfig,
        keys: Keys,
        clock: Callable[[], float] = time.time,
        policy: AccessPolicy | None = None,
    ) -> ZenohLink:
        """``policy`` is Zenoh's access control, enforced when peers authenticate."""
        loop = asyncio.get_running_loop()
        try:
            session = await loop.run_in_executor(None, open_session, config, policy)
        except zenoh.ZError as exc:
            raise ZenohError(f"cannot open the Zenoh session ({config.mode}): {exc}") from exc
        return cls(session, keys, loop, clock, client=config.mode == "client")

    def subscribe(
        self,
        key: str,
        deliver: Callable[[list[Item]], None],
        remote_only: bool = False,
        limit: int = 4096,
    ) -> Subscription:
        """Samples on ``key`` arrive at ``deliver`` on the loop, in batches, until the
        subscription returned is undeclared; ``remote_only``: not this session's own."""
        inbox = Inbox(self.loop, limit, deliver)

        def on_sample(sample: zenoh.Sample) -> None:
            attachment = sample.attachment
            extra = attachment.to_bytes() if attachment is not None else None
            inbox.push((str(sample.key_expr), sample.payload.to_bytes(), self.clock(), extra))

        origin = zenoh.Locality.REMOTE if remote_only else zenoh.Locality.ANY
        subscriber: Any = self.session.declare_subscriber(key, on_sample, allowed_origin=origin)
        self._declared.append(subscriber)
        self.inboxes.append(inbox)

        def undeclare() -> None:
            self._declared.remove(subscriber)
            self.inboxes.remove(inbox)
            self.dropped_before += inbox.dropped
            subscriber.undeclare()

        return _Undeclare(undeclare)

    def watch_liveliness(self, key: str, changed: Callable[[str, bool], None]) -> None:
        """``changed(key, alive)`` on the loop for each token on ``key`` (present ones first)."""

        def on_token(sample: zenoh.Sample) -> None:
            alive = sample.kind == zenoh.SampleKind.PUT
            with contextlib.suppress(RuntimeError):
                self.loop.call_soon_threadsafe(changed, str(sample.key_expr), alive)

        subscriber = self.session.liveliness().declare_subscriber(key, on_token, history=True)
        self._declared.append(subscriber)

    def announce(self, key: str) -> None:
        """Declare a liveliness token: others see this process alive while it lives."""
        self._declared.append(self.session.liveliness().declare_token(key))

    def publish(self, key: str, payload: bytes, schema: str) -> None:
        """Put JSON on ``key``, its encoding ``application/json;<schema>`` for tools to read."""
        publisher = self._publishers.pop(key, None)
        if publisher is None:
            publisher = self.session.declare_publisher(key, encoding=json_encoding(schema))
            self._declared.append(publisher)
            if len(self._publishers) >= PUBLISHERS_KEPT:  # the least recently used goes
                oldest = self._publishers.pop(next(iter(self._publishers)))
                self._declared.remove(oldest)
                oldest.undeclare()
        self._publishers[key] = publisher  # the most recently used last
        publisher.put(payload)

    def answer(self, key: str, reply: Callable[[], bytes], schema: str) -> None:
        """A queryable on ``key``; ``reply()`` runs on the loop and its bytes (JSON following
        ``schema``) are the answer."""
        encoding = json_encoding(schema)

        def respond(query: zenoh.Query) -> None:
            with query:  # finalised (the querier told it is complete) on leaving
                query.reply(key, reply(), encoding=encoding)

        def on_query(query: zenoh.Query) -> None:
            try:
                self.loop.call_soon_threadsafe(respond, query)
            except RuntimeError:  # the loop has closed: finalise it unanswered
                with query:
                    pass

        self._declared.append(self.session.declare_queryable(key, on_query))

    @property
    def dropped(self) -> int:
        """Samples dropped because the loop fell behind (oldest first)."""
        return self.dropped_before + sum(inbox.dropped for inbox in self.inboxes)

    @property
    def reachable(self) -> bool:
        """A client with no router hears no one (Zenoh drops a router as its link closes)."""
        return not self.client or bool(self.session.info.routers_zid())

    async def close(self) -> None:
        """Undeclare everything, then close the session (off the loop: it may take a moment)."""
        for entity in reversed(self._declared):
            entity.undeclare()
        self._declared.clear()
        self._publishers.clear()
        await self.loop.run_in_executor(None, self.session.close)
