"""The flight log on disk: one MCAP file, so Foxglove opens a flight as its live view showed it.

Channels (``docs/flight-log.md``): the live view's, in Foxglove's schemas
(``companion/shell/live_view.py``), and three JSON ones with their JSON schemas: the
:class:`~companion.core.record.Header` on ``/companion/header`` (first), the decision trace on
``/companion/tick`` (one message per control tick) and, in simulation, the truth on
``/sim/truth``. Log times are UNIX nanoseconds: ``epoch_s + t``. Reading checks every record and
names the first bad one.
"""

from __future__ import annotations

import functools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from pydantic import BaseModel, ValidationError

from companion.core.record import FORMAT, Header, TickRecord, TruthRecord
from companion.core.scene import Scene
from companion.errors import FlightLogError
from companion.shell.live_view import SceneChannels

HEADER_TOPIC = "/companion/header"
TICK_TOPIC = "/companion/tick"
TRUTH_TOPIC = "/sim/truth"
LOG_GRID_PERIOD_S = 2.0
"""The grids less often than the live view's: a float potential is most of a log's size (u-trap:
1.4 MB at 2 s, 5 MB at 0.5 s)."""
RECORDS: dict[str, type[BaseModel]] = {
    HEADER_TOPIC: Header,
    TICK_TOPIC: TickRecord,
    TRUTH_TOPIC: TruthRecord,
}


@dataclass
class FlightLog:
    header: Header
    ticks: list[TickRecord] = field(default_factory=list)
    truth: list[TruthRecord] = field(default_factory=list)


def _json_channel(
    context: foxglove.Context, topic: str, model: type[BaseModel]
) -> foxglove.Channel:
    name = {HEADER_TOPIC: FORMAT, TICK_TOPIC: "companion.tick/1", TRUTH_TOPIC: "sim.truth/1"}
    schema = foxglove.Schema(name=name[topic], encoding="jsonschema", data=_json_schema(model))
    return foxglove.Channel(topic, schema=schema, message_encoding="json", context=context)


@functools.cache
def _json_schema(model: type[BaseModel]) -> bytes:
    """``model``'s JSON schema, made once a process (pydantic took 5 ms for the three of a
    log, every flight of a suite)."""
    return json.dumps(model.model_json_schema()).encode()


class FlightLogWriter:
    """Keeps records as they come, from any thread, and writes them to the MCAP at ``path`` if
    given: ``with FlightLogWriter(header, path) as w:``; ``w.log`` is the flight so far.

    ``epoch_s``: the UNIX time of the records' ``t = 0`` (default: now; a real-time flight sets
    it when its clock starts, before the first record). ``keep``: also keep the records in
    ``log`` (a service that flies for days keeps them on disk only). ``scenes``: also write the
    scene's channels (``live_view.SceneChannels``), for Foxglove; without them the core makes
    no scene, and the log holds the records alone."""

    def __init__(
        self,
        header: Header,
        path: Path | None = None,
        epoch_s: float | None = None,
        keep: bool = True,
        scenes: bool = True,
    ) -> None:
        self.log = FlightLog(header)
        self.keep = keep
        self.epoch_s = time.time() if epoch_s is None else epoch_s
        self._writer: foxglove.mcap.MCAPWriter | None = None
        self._channels: dict[str, foxglove.Channel] = {}
        self._scenes: SceneChannels | None = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            context = self._context = foxglove.Context()  # its channels close when it goes
            options = MCAPWriteOptions(compression=MCAPCompression.Lz4)  # a tick's budget: fast
            try:
                self._writer = foxglove.open_mcap(
                    path, allow_overwrite=True, context=context, writer_options=options
                )
            except RuntimeError as exc:  # foxglove's FoxgloveError
                raise FlightLogError(f"{path}: cannot write the flight log: {exc}") from None
            self._channels = {t: _json_channel(context, t, m) for t, m in RECORDS.items()}
            self._scenes = SceneChannels(context, LOG_GRID_PERIOD_S) if scenes else None
            self._write(HEADER_TOPIC, header, 0.0)

    def _write(self, topic: str, record: BaseModel, t: float) -> None:
        """``model_dump_json``'s bytes, straight from pydantic's serializer (a record a physics
        step: its ``str`` and ``encode`` were a fifth of the write)."""
        if self._writer is not None:
            at = int((self.epoch_s + t) * 1e9)
            self._channels[topic].log(record.__pydantic_serializer__.to_json(record), log_time=at)

    def tick(self, record: TickRecord) -> None:
        if self.keep:
            self.log.ticks.append(record)
        self._write(TICK_TOPIC, record, record.t)

    def truth(self, record: TruthRecord) -> None:
        if self.keep:
            self.log.truth.append(record)
        self._write(TRUTH_TOPIC, record, record.t)

    def scene_sink(self, offset_s: float) -> Callable[[Scene], None] | None:
        """Where scenes go (None if nothing is written); ``offset_s`` turns a scene's ``t``
        into UNIX time: 0 for the daemon's clock, ``epoch_s`` for lockstep's."""
        scenes = self._scenes
        if scenes is None:
            return None
        scenes.offset_s = offset_s
        return scenes.show

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read(path: Path) -> FlightLog:
    """Read and check a flight log; raise :class:`FlightLogError` naming the first bad record."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    log: FlightLog | None = None
    counts = dict.fromkeys(RECORDS, 0)
    try:
        with path.open("rb") as f:
            for _, channel, message in make_reader(f).iter_messages(topics=list(RECORDS)):
                topic = channel.topic
                counts[topic] += 1
                try:
                    record = RECORDS[topic].model_validate_json(message.data)
                except ValidationError as exc:
                    first = exc.errors()[0]
                    where = ".".join(str(p) for p in first["loc"]) or "(message)"
                    raise FlightLogError(
                        f"{path}: {topic} message {counts[topic]}: {where}: {first['msg']} "
                        f"(is this a {FORMAT} file?)"
                    ) from None
                if isinstance(record, Header):
                    log = FlightLog(record)
                elif log is None:
                    raise FlightLogError(f"{path}: a {topic} message before the header")
                elif isinstance(record, TickRecord):
                    log.ticks.append(record)
                elif isinstance(record, TruthRecord):
                    log.truth.append(record)
    except OSError as exc:
        raise FlightLogError(f"{path}: cannot read: {exc}") from None
    except (McapError, ValueError, EOFError) as exc:  # not MCAP, or cut short
        raise FlightLogError(f"{path}: not a complete MCAP flight log ({exc})") from None
    if log is None:
        raise FlightLogError(f"{path}: no {HEADER_TOPIC} message: not a {FORMAT} file")
    log.ticks.sort(key=lambda r: r.t)
    log.truth.sort(key=lambda r: r.t)
    return log
