"""Checking obstacle reports as they arrive: nothing malformed, implausible or stale gets through.

Each payload is judged in this order, and the first failure names the reason it is rejected:
``too_large`` (over the size limit), ``invalid_json``, ``not_finite`` (NaN or infinity: Python's
JSON reader accepts them, the schema may not), ``schema`` (not an ``ObstacleReport``),
``source_mismatch`` (the report's ``source`` is not its key's), ``implausible`` (coordinates,
sizes or speeds beyond the configured range), ``stale`` or ``future`` (the stamp against the
receiver's clock), ``seq_regress`` (a sequence number not above the last one), ``no_pose`` (a
body-frame report with no vehicle pose at its stamp). Rejections are counted by reason and
source and logged at most once per interval per pair. Staleness and loss are the application's
to judge (Zenoh's "reliable" does not retransmit): each source's age and loss rate (from
sequence gaps) are known at every moment. Nothing here reads a clock: ``now`` is passed in.
"""

from __future__ import annotations

import json
import logging
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import Field, ValidationError

from companion.core.section import Section
from companion.core.wire import DetectedObject, ObstacleReport

log = logging.getLogger(__name__)

REASONS = (
    "too_large",
    "invalid_json",
    "not_finite",
    "schema",
    "source_mismatch",
    "implausible",
    "stale",
    "future",
    "seq_regress",
    "no_pose",
)

Pose = tuple[float, float, float]
"""``(north, east, yaw)`` of the vehicle [m, m, rad]."""


class IngestConfig(Section):
    """Limits on what a report may contain; beyond them it is rejected."""

    max_payload_bytes: int = Field(262_144, gt=0, description="largest accepted payload [bytes]")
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
    last_seq: int = -1
    last_stamp: float = -math.inf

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
    ) -> None:
        self.config = config or IngestConfig()
        self.pose_at = pose_at
        self.sources: dict[str, SourceHealth] = {}
        self.rejected: Counter[tuple[str, str]] = Counter()
        self._logged: dict[tuple[str, str], float] = {}

    def accept(self, source: str, payload: bytes, now: float) -> ObstacleReport | Rejection:
        """The report in the local frame, or why it was rejected (counted and logged)."""
        verdict = self._judge(source, payload, now)
        if isinstance(verdict, Rejection):
            self._count(verdict, now)
            return verdict
        health = self.sources.setdefault(source, SourceHealth())
        if health.last_seq >= 0:
            health.lost += verdict.seq - health.last_seq - 1
        health.received += 1
        health.last_seq = verdict.seq
        health.last_stamp = verdict.stamp_s
        return verdict

    def _judge(self, source: str, payload: bytes, now: float) -> ObstacleReport | Rejection:
        c = self.config
        if len(payload) > c.max_payload_bytes:
            return Rejection("too_large", source, f"{len(payload)} bytes > {c.max_payload_bytes}")
        try:
            data = json.loads(payload, parse_constant=_refuse_constant)
        except _NotFiniteError as exc:
            return Rejection("not_finite", source, f"{exc} in the report")
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:  # '[' * 5000 recurses
            return Rejection("invalid_json", source, str(exc)[:120])
        try:
            report = ObstacleReport.model_validate(data)
        except ValidationError as exc:
            first = exc.errors()[0]
            where = ".".join(str(p) for p in first["loc"])
            return Rejection("schema", source, f"{where}: {first['msg']}"[:160])
        if report.source != source:
            return Rejection("source_mismatch", source, f"report says source {report.source!r}")
        implausible = self._implausible(report)
        if implausible:
            return Rejection("implausible", source, implausible)
        if now - report.stamp_s > c.max_age_s:
            return Rejection("stale", source, f"stamp {now - report.stamp_s:.3f} s old")
        if report.stamp_s - now > c.max_future_s:
            return Rejection("future", source, f"stamp {report.stamp_s - now:.3f} s ahead")
        last = self.sources.get(source)
        if last is not None and report.seq <= last.last_seq:
            return Rejection("seq_regress", source, f"seq {report.seq} after {last.last_seq}")
        if report.frame == "body":
            pose = self.pose_at(report.stamp_s)
            if pose is None:
                return Rejection("no_pose", source, "no vehicle pose at the report's stamp")
            report = to_local(report, pose)
        return report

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
        for p in report.points_m:
            if max(abs(p[0]), abs(p[1])) > c.max_coordinate_m:
                return f"point {p} is beyond {c.max_coordinate_m} m"
        return None

    def _count(self, rejection: Rejection, now: float) -> None:
        key = (rejection.reason, rejection.source)
        self.rejected[key] += 1
        if now - self._logged.get(key, -math.inf) >= self.config.log_interval_s:
            self._logged[key] = now
            log.warning(
                "rejected a report from %s: %s (%s); %d so far, fix the sender",
                rejection.source,
                rejection.reason,
                rejection.detail,
                self.rejected[key],
            )

    def drop_source(self, source: str) -> None:
        """Forget a source (its liveliness token went away): a new one starts afresh."""
        self.sources.pop(source, None)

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
                }
                for name, h in sorted(self.sources.items())
            },
        }
