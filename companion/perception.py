"""From payloads to tracks: ingest checks each report, the tracker fuses the objects.

The stage the daemon runs for every batch off the wire: accepted reports go to the tracker in
stamp order; their surface points are kept, with their stamps, as static evidence for the grid
(not tracked); a source whose liveliness token disappears is dropped from both at once.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from companion.ingest import Ingest, Rejection
from companion.tracker import Tracker, TrackEstimate
from companion.wire import ObstacleReport


@dataclass(frozen=True)
class Evidence:
    """Surface points of one report."""

    source: str
    stamp_s: float
    points_m: tuple[tuple[float, float], ...]


class Perception:
    """Ingest, tracker and point evidence; ``now`` always comes in from the caller."""

    def __init__(self, ingest: Ingest, tracker: Tracker, evidence_limit: int = 256) -> None:
        self.ingest = ingest
        self.tracker = tracker
        self.evidence: deque[Evidence] = deque(maxlen=evidence_limit)
        self.estimates: list[TrackEstimate] = []

    def take(
        self, items: Iterable[tuple[str, bytes]], now: float
    ) -> list[ObstacleReport | Rejection]:
        """Judge ``(source, payload)`` pairs, track the accepted ones; return every verdict."""
        verdicts = [self.ingest.accept(source, payload, now) for source, payload in items]
        reports = [v for v in verdicts if isinstance(v, ObstacleReport)]
        for r in reports:
            if r.points_m:
                self.evidence.append(Evidence(r.source, r.stamp_s, r.points_m))
        self.estimates = self.tracker.step(reports, now)
        return verdicts

    def drop_source(self, source: str) -> None:
        self.ingest.drop_source(source)
        self.tracker.drop_source(source)
        self.evidence = deque(
            (e for e in self.evidence if e.source != source), maxlen=self.evidence.maxlen
        )

    def status(self, now: float) -> dict[str, Any]:
        return self.ingest.status(now) | {
            "tracks": len(self.tracker.tracks),
            "confirmed_tracks": sum(t.confirmed for t in self.tracker.tracks),
        }
