"""Checking obstacle reports as they arrive: nothing malformed, implausible or stale gets through.

Each payload is judged in this order, and the first failure names the reason it is rejected:
``too_large`` (over the size limit), ``invalid_json``, ``not_finite`` (NaN or infinity: Python's
JSON reader accepts them, the schema may not), ``schema`` (not an ``ObstacleReport``),
``unknown_source`` (not one of the configured sources), ``too_many_sources`` (a new source when
``max_sources`` are live), ``too_many`` (more objects or points than a report may carry),
``source_mismatch`` (the report's ``source`` is not its key's), ``implausible`` (coordinates,
sizes or speeds beyond the configured range), ``stale`` or ``future`` (the stamp against the
receiver's clock), ``seq_regress`` (a sequence number already seen), ``no_pose`` (a
body-frame report with no vehicle pose at its stamp).

Sequence numbers run per stream: a source may have several (a restarted sensor, or a second
publisher on the same key), and a report continues the stream just below it, within
``max_seq_jump``. A number far from every stream opens a new one, flagged (``new_streams``)
but accepted: a spoofer's huge ``seq`` can never lock the real sensor out. State is bounded:
at most ``max_sources`` sources (one silent for ``source_timeout_s`` gives its place up) and
``MAX_STREAMS`` streams each; rejections from sources that are not live count under ``*``.
Rejections are counted by reason and source and logged through a :class:`Throttle`. Staleness
and loss are the application's to judge (Zenoh's "reliable" does not retransmit): each
source's age and loss rate (from sequence gaps) are known at every moment. Nothing here reads a
clock: ``now`` is passed in.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pydantic import Field, ValidationError
from pydantic_core import from_json

from companion.core import autopilot_sensors, ros
from companion.core.ros import RosSection, RosSensor
from companion.core.section import Section
from companion.core.throttle import Throttle
from companion.core.wire import DetectedObject, ObstacleReport

log = logging.getLogger(__name__)

ROS_REASONS = ("cdr", "wrong_type", "type_hash", "unknown_frame")
"""What only a ROS 2 message can be refused for (``companion/core/ros.py``)."""
REASONS = (
    "too_large",
    "invalid_json",
    "not_finite",
    "schema",
    "unknown_source",
    "too_many_sources",
    "too_many",
    "source_mismatch",
    "implausible",
    "stale",
    "future",
    "seq_regress",
    "no_pose",
    *ROS_REASONS,
)

MAX_STREAMS = 4
"""Sequence streams remembered per source (the least recently continued goes first)."""
ANY_SOURCE = "*"
"""Where rejections of sources that are not live are counted."""

Pose = tuple[float, float, float]
"""``(north, east, yaw)`` of the vehicle [m, m, rad]."""


class IngestConfig(Section):
    """Limits on what a report may contain; beyond them it is rejected."""

    max_payload_bytes: int = Field(262_144, gt=0, description="largest accepted payload [bytes]")
    max_ros_payload_bytes: int = Field(
        8_388_608, gt=0, description="largest accepted ROS 2 message (a point cloud) [bytes]"
    )
    max_objects: int = Field(256, ge=0, description="most objects one report may carry")
    max_points: int = Field(4096, ge=0, description="most surface points one report may carry")
    sources: list[str] = Field(
        default_factory=list,
        description="the only sources accepted (empty: any, up to max_sources)",
    )
    max_sources: int = Field(16, ge=1, le=1024, description="sources followed at once")
    source_timeout_s: float = Field(
        5.0, gt=0, description="a source silent this long gives its place to a new one [s]"
    )
    max_seq_jump: int = Field(
        1000, ge=1, description="a seq further ahead than this opens a new stream (flagged)"
    )
    max_coordinate_m: float = Field(
        5_000.0, gt=0, description="farthest plausible position from the local origin [m]"
    )
    max_size_m: float = Field(200.0, gt=0, description="largest plausible object extent [m]")
    max_speed_mps: float = Field(80.0, gt=0, description="fastest plausible object [m/s]")
    max_age_s: float = Field(1.0, gt=0, description="oldest accepted stamp, behind now [s]")
    max_future_s: float = Field(0.25, ge=0, description="latest accepted stamp, ahead of now [s]")
    log_interval_s: float = Field(5.0, gt=0, description="one log line per reason and source per")


@dataclass(frozen=True)
class Rejection:
    reason: str
    source: str
    detail: str


@dataclass
class SourceHealth:
    """What is known about one source at every moment."""

    received: int = 0
    lost: int = 0
    streams: list[int] = field(default_factory=list)
    """The last ``seq`` of each stream, the most recently continued last."""
    new_streams: int = 0
    """Streams opened after the first: restarts, or a second publisher on this key."""
    last_stamp: float = -math.inf
    last_heard: float = -math.inf
    """Arrival of the last accepted report (the receiver's clock)."""

    def stream_for(self, seq: int, max_jump: int) -> int | None:
        """The index of the stream ``seq`` continues (the closest below it), or None."""
        best: int | None = None
        for i, last in enumerate(self.streams):
            if last < seq <= last + max_jump and (best is None or last > self.streams[best]):
                best = i
        return best

    def repeats(self, seq: int, max_jump: int) -> bool:
        """``seq`` is at or just behind a stream's last: a duplicate or a replay."""
        return any(last - max_jump <= seq <= last for last in self.streams)

    def take(self, seq: int, stream: int | None) -> None:
        """Count ``seq`` on its stream (a new one when None)."""
        if stream is None:
            self.new_streams += bool(self.streams)
            self.streams = [*self.streams[-(MAX_STREAMS - 1) :], seq]
            return
        self.lost += seq - self.streams[stream] - 1
        del self.streams[stream]
        self.streams.append(seq)

    def age(self, now: float) -> float:
        return now - self.last_stamp

    @property
    def loss_rate(self) -> float:
        total = self.received + self.lost
        return self.lost / total if total else 0.0


class _NotFiniteError(ValueError):
    """Raised by the JSON reader on ``NaN``, ``Infinity`` or ``-Infinity``."""


def _refuse_constant(name: str) -> float:
    raise _NotFiniteError(name)


def parsed(payload: bytes) -> Any:
    """The payload's JSON value. pydantic's reader (jiter) first: a report's 3 KB in 20 us
    against Python's 66; whatever it reads, Python's reader reads as the same value (a test).
    What it refuses (NaN, a byte-order mark, a lone surrogate, deep nesting) goes to Python's,
    which reads it or names what is wrong: ``not_finite`` apart from ``invalid_json``."""
    try:
        return from_json(payload, allow_inf_nan=False)
    except ValueError:
        return json.loads(payload, parse_constant=_refuse_constant)


def _rotate(vector: tuple[float, float], yaw: float) -> tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * vector[0] - s * vector[1], s * vector[0] + c * vector[1])


def to_local(report: ObstacleReport, pose: Pose) -> ObstacleReport:
    """A body-frame report (``[forward, right]``) in the local frame, by the pose at its stamp."""
    north, east, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)

    def place(p: tuple[float, float]) -> tuple[float, float]:
        dn, de = _rotate(p, yaw)
        return (north + dn, east + de)

    def obj(o: DetectedObject) -> DetectedObject:
        cov = o.covariance_m2
        if cov is not None:
            (a, b), (_, d) = cov
            cov = (  # R C R^T
                (c * c * a - 2 * c * s * b + s * s * d, c * s * (a - d) + (c * c - s * s) * b),
                (c * s * (a - d) + (c * c - s * s) * b, s * s * a + 2 * c * s * b + c * c * d),
            )
        size = o.size_m
        if o.shape == "box":  # the local axis-aligned box that holds the turned one
            a_, b_ = size
            size = (abs(c) * a_ + abs(s) * b_, abs(s) * a_ + abs(c) * b_)
        return o.model_copy(
            update={
                "position_m": place(o.position_m),
                "velocity_mps": None if o.velocity_mps is None else _rotate(o.velocity_mps, yaw),
                "covariance_m2": cov,
                "size_m": size,
            }
        )

    return report.model_copy(
        update={
            "frame": "local_ned",
            "objects": tuple(obj(o) for o in report.objects),
            "points_m": tuple(place(p) for p in report.points_m),
        }
    )


class Ingest:
    """Judges payloads, keeps per-source health and the rejection counters."""

    def __init__(
        self,
        config: IngestConfig | None = None,
        pose_at: Callable[[float], Pose | None] = lambda t: None,
        ros: RosSection | None = None,
    ) -> None:
        self.config = config or IngestConfig()
        self.pose_at = pose_at
        self.ros = ros or RosSection()
        self.ros_sensors = {s.name: s for s in self.ros.sensors}
        self.sources: dict[str, SourceHealth] = {}
        self.rejected: Counter[tuple[str, str]] = Counter()
        self.dropped_returns: Counter[str] = Counter()
        """Per ROS or autopilot source: readings without a return (REP-117's NaN, a
        rangefinder out of its limits), dropped."""
        self.arrivals: Counter[str] = Counter()
        self.log_throttle = Throttle(self.config.log_interval_s)

    def accept(
        self,
        source: str,
        payload: bytes,
        now: float,
        key: str = "",
        attachment: bytes | None = None,
    ) -> ObstacleReport | Rejection | None:
        """The report in the local frame, or why it was rejected (counted and logged). A ROS 2
        sensor's message also needs the ``key`` it came on and its ``attachment``; the flight
        controller's sensors come on ``mavlink/<MESSAGE>`` keys (``autopilot_sensors.py``). A
        sensor facing up or down gives None: nothing for the planner."""
        sensor = self.ros_sensors.get(source) if key else None
        if autopilot_sensors.is_key(key):
            verdict = self._judge_autopilot(key, payload, now)
            if verdict is None:
                return None
        elif sensor is not None:
            verdict = self._judge_ros(sensor, key, payload, attachment, now)
        else:
            verdict = self._judge(source, payload, now)
        if isinstance(verdict, Rejection):
            self._count(verdict, now)
            return verdict
        report, stream = verdict
        source = report.source  # an autopilot sensor's is known once read
        if source not in self.sources and len(self.sources) >= self.config.max_sources:
            self.drop_source(self._least_heard())  # silent long enough: _room_for said so
        health = self.sources.setdefault(source, SourceHealth())
        health.take(report.seq, stream)
        health.received += 1
        health.last_stamp = report.stamp_s
        health.last_heard = now
        return report

    def _room_for(self, source: str, now: float) -> Rejection | None:
        """Whether ``source`` may be followed: configured, and, if it is new, either a free
        place or a source silent long enough to give its place up (in :meth:`accept`)."""
        c = self.config
        configured = source in c.sources or source in self.ros_sensors
        # an autopilot.* source came on the autopilot link (a Zenoh report under it is refused)
        if c.sources and not configured and not autopilot_sensors.is_source(source):
            return Rejection("unknown_source", source, f"not one of {c.sources}")
        if source in self.sources or len(self.sources) < c.max_sources:
            return None
        if now - self.sources[self._least_heard()].last_heard < c.source_timeout_s:
            return Rejection("too_many_sources", source, f"{c.max_sources} sources are live")
        return None

    def _least_heard(self) -> str:
        return min(self.sources, key=lambda s: self.sources[s].last_heard)

    def _judge(
        self, source: str, payload: bytes, now: float
    ) -> tuple[ObstacleReport, int | None] | Rejection:
        c = self.config
        if len(payload) > c.max_payload_bytes:
            return Rejection("too_large", source, f"{len(payload)} bytes > {c.max_payload_bytes}")
        try:
            data = parsed(payload)
        except _NotFiniteError as exc:
            return Rejection("not_finite", source, f"{exc} in the report")
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:  # '[' * 5000 recurses
            return Rejection("invalid_json", source, str(exc)[:120])
        if autopilot_sensors.is_source(source):
            why = f"{autopilot_sensors.SOURCE_PREFIX}* is the flight controller's, not Zenoh's"
            return Rejection("unknown_source", source, why)
        room = self._room_for(source, now)
        if room is not None:
            return room
        if isinstance(data, dict):  # counted before the schema builds thousands of objects
            for part, limit in (("objects", c.max_objects), ("points_m", c.max_points)):
                items = data.get(part)
                if isinstance(items, list) and len(items) > limit:
                    return Rejection("too_many", source, f"{len(items)} {part} > {limit}")
        try:
            report = ObstacleReport.model_validate(data)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"])
            return Rejection("schema", source, f"{where}: {first['msg']}"[:160])
        if report.source != source:
            return Rejection("source_mismatch", source, f"report says source {report.source!r}")
        return self._checked(report, now)

    def _judge_autopilot(
        self, key: str, payload: bytes, now: float
    ) -> tuple[ObstacleReport, int | None] | Rejection | None:
        """A range sensor of the flight controller, then the checks every report gets."""
        name = (
            autopilot_sensors.SOURCE_PREFIX + key.removeprefix(autopilot_sensors.KEY_PREFIX).lower()
        )
        if len(payload) > self.config.max_payload_bytes:
            limit = self.config.max_payload_bytes
            return Rejection("too_large", name, f"{len(payload)} bytes > {limit}")
        decoded = autopilot_sensors.decode(key, payload, now, self._yaw_at)
        if isinstance(decoded, autopilot_sensors.Refused):
            return Rejection(decoded.reason, name, decoded.detail)
        if decoded.report is None:
            return None
        room = self._room_for(decoded.source, now)
        if room is not None:
            return room
        self.arrivals[decoded.source] += 1  # MAVSDK does not give MAVLink's sequence number
        self.dropped_returns[decoded.source] += decoded.no_return
        report = decoded.report.model_copy(update={"seq": self.arrivals[decoded.source]})
        return self._checked(report, now)

    def _yaw_at(self, t: float) -> float | None:
        pose = self.pose_at(t)
        return None if pose is None else pose[2]

    def _judge_ros(
        self,
        sensor: RosSensor,
        key: str,
        payload: bytes,
        attachment: bytes | None,
        now: float,
    ) -> tuple[ObstacleReport, int | None] | Rejection:
        """A ROS 2 message (``companion/core/ros.py``), then the checks every report gets. Its
        ``seq`` is rmw_zenoh's sequence number, or the count of messages from the bridge."""
        source = sensor.name
        if len(payload) > self.config.max_ros_payload_bytes:
            limit = self.config.max_ros_payload_bytes
            return Rejection("too_large", source, f"{len(payload)} bytes > {limit}")
        room = self._room_for(source, now)
        if room is not None:
            return room
        self.arrivals[source] += 1
        seq = ros.sequence_number(attachment) if sensor.keys == "rmw_zenoh" else None
        decoded = ros.decode(
            self.ros,
            sensor,
            key,
            payload,
            self.arrivals[source] if seq is None or seq < 0 else seq,
            self.pose_at,
            self.config.max_points,
        )
        if isinstance(decoded, ros.Refused):
            return Rejection(decoded.reason, source, decoded.detail)
        self.dropped_returns[source] += decoded.dropped_returns
        return self._checked(decoded.report, now)

    def _checked(
        self, report: ObstacleReport, now: float
    ) -> tuple[ObstacleReport, int | None] | Rejection:
        """What every report must pass, whatever its wire format: plausible, fresh, in sequence,
        in the local frame."""
        c, source = self.config, report.source
        implausible = self._implausible(report)
        if implausible:
            return Rejection("implausible", source, implausible)
        if now - report.stamp_s > c.max_age_s:
            return Rejection("stale", source, f"stamp {now - report.stamp_s:.3f} s old")
        if report.stamp_s - now > c.max_future_s:
            return Rejection("future", source, f"stamp {report.stamp_s - now:.3f} s ahead")
        health = self.sources.get(source)
        stream = None if health is None else health.stream_for(report.seq, c.max_seq_jump)
        if stream is None and health is not None and health.repeats(report.seq, c.max_seq_jump):
            return Rejection("seq_regress", source, f"seq {report.seq} was already seen")
        if report.frame == "body":
            pose = self.pose_at(report.stamp_s)
            if pose is None:
                return Rejection("no_pose", source, "no vehicle pose at the report's stamp")
            report = to_local(report, pose)
        return report, stream

    def _implausible(self, report: ObstacleReport) -> str | None:
        c = self.config
        for o in report.objects:
            if max(abs(o.position_m[0]), abs(o.position_m[1])) > c.max_coordinate_m:
                return f"object at {o.position_m} is beyond {c.max_coordinate_m} m"
            if min(o.size_m) < 0 or max(o.size_m) > c.max_size_m:
                return f"object size {o.size_m} is outside 0..{c.max_size_m} m"
            if o.velocity_mps is not None and math.hypot(*o.velocity_mps) > c.max_speed_mps:
                return f"object speed {o.velocity_mps} is above {c.max_speed_mps} m/s"
            if o.covariance_m2 is not None:
                (a, b), (b2, d) = o.covariance_m2
                largest = c.max_size_m**2
                if b != b2 or a < 0 or d < 0 or a * d < b * b or max(a, d) > largest:
                    return (
                        f"covariance {o.covariance_m2} is not symmetric positive semi-definite "
                        f"with variances up to {largest:g} m^2"
                    )
        # hundreds of points from a wall: one pass over their floats (an array of them, 3 x)
        coordinates = itertools.chain.from_iterable(report.points_m)
        if report.points_m and max(map(abs, coordinates)) > c.max_coordinate_m:
            p = max(report.points_m, key=lambda p: max(abs(p[0]), abs(p[1])))
            return f"point {p} is beyond {c.max_coordinate_m} m"
        return None

    def _count(self, rejection: Rejection, now: float) -> None:
        source = rejection.source if rejection.source in self.sources else ANY_SOURCE
        key = (rejection.reason, source)
        self.rejected[key] += 1
        if self.log_throttle.allow(key, now):
            log.warning(
                "rejected a report from %s: %s (%s); %d so far, fix the sender",
                rejection.source,
                rejection.reason,
                rejection.detail,
                self.rejected[key],
            )

    def drop_source(self, source: str) -> None:
        """Forget a source (its liveliness token went away, or it gave its place up): a new one
        starts afresh, and its rejections are kept under ``*``."""
        self.sources.pop(source, None)
        for reason, name in [key for key in self.rejected if key[1] == source]:
            self.rejected[(reason, ANY_SOURCE)] += self.rejected.pop((reason, name))

    def status(self, now: float) -> dict[str, Any]:
        """Counters and per-source health, for the status message."""
        by_reason: Counter[str] = Counter()
        for (reason, _), n in self.rejected.items():
            by_reason[reason] += n
        return {
            "rejected": dict(by_reason),
            "rejected_by_source": {f"{s}/{r}": n for (r, s), n in sorted(self.rejected.items())},
            "sources": {
                name: {
                    "age_s": round(h.age(now), 3),
                    "received": h.received,
                    "lost": h.lost,
                    "loss_rate": round(h.loss_rate, 4),
                    "new_streams": h.new_streams,
                }
                | (
                    {"dropped_returns": self.dropped_returns[name]}
                    if name in self.ros_sensors or autopilot_sensors.is_source(name)
                    else {}
                )
                for name, h in sorted(self.sources.items())
            },
        }
