"""A Foxglove WebSocket client for tests: what Foxglove's app does when it opens a connection.

It speaks the protocol itself (``websockets``, subprotocol ``foxglove.sdk.v1``): reads the
server's ``advertise``, subscribes, and decodes each binary ``messageData`` frame (opcode 1,
subscription id u32, log time u64, payload) with the protobuf schema the server advertised,
so nothing of the SDK under test decodes its own output.
"""

from __future__ import annotations

import asyncio
import base64
import json
import struct
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

SUBPROTOCOL = "foxglove.sdk.v1"


class FoxgloveClient:
    def __init__(self, socket: Any) -> None:
        self.socket = socket
        self.channels: dict[str, dict[str, Any]] = {}
        """Advertised channels by topic."""
        self.pool = descriptor_pool.DescriptorPool()
        self.subscribed: dict[int, str] = {}

    async def advertised(self, topics: set[str], timeout: float = 10.0) -> dict[str, Any]:
        """Read until every topic in ``topics`` is advertised; the channels by topic."""
        async with asyncio.timeout(timeout):
            while not topics <= set(self.channels):
                frame = await self.socket.recv()
                if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
                    for channel in json.loads(frame)["channels"]:
                        self.channels[channel["topic"]] = channel
        return self.channels

    async def subscribe(self, *topics: str) -> None:
        subscriptions = []
        for topic in topics:
            channel = self.channels[topic]
            sub_id = len(self.subscribed) + 1
            self.subscribed[sub_id] = topic
            subscriptions.append({"id": sub_id, "channelId": channel["id"]})
        await self.socket.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def _decode(self, topic: str, payload: bytes) -> Any:
        channel = self.channels[topic]
        assert channel["encoding"] == "protobuf", channel
        files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
        for file in files.file:
            try:
                self.pool.FindFileByName(file.name)
            except KeyError:
                self.pool.Add(file)
        kind = self.pool.FindMessageTypeByName(channel["schemaName"])
        return message_factory.GetMessageClass(kind).FromString(payload)

    async def message(self, topic: str, timeout: float = 10.0) -> tuple[int, Any]:
        """The next message on ``topic`` (subscribed): its log time [ns] and decoded body."""
        async with asyncio.timeout(timeout):
            while True:
                frame = await self.socket.recv()
                if isinstance(frame, bytes) and frame[0] == 1:
                    sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                    if self.subscribed.get(sub_id) == topic:
                        return log_time, self._decode(topic, frame[13:])


@asynccontextmanager
async def connect(url: str) -> AsyncIterator[FoxgloveClient]:
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as socket:
        yield FoxgloveClient(socket)
