"""From payloads to tracks: ingest checks each report, the tracker fuses the objects.

The stage the daemon runs for every batch off the wire: every payload is judged; of the accepted
reports, the newest of each source goes to the tracker (in stamp order). A batch holds several
reports of one source only when the loop has fallen behind, and then the older scans are
superseded by the newer one (counted): the obstacle picture stays current instead of queueing.
Surface points are kept, with their stamps, as static evidence for the grid (not tracked); a
source whose liveliness token disappears is dropped from all of it at once.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from typing import Any, NamedTuple

from companion.core.ingest import Ingest, Rejection
from companion.core.tracker import Tracker
from companion.core.types import Evidence
from companion.core.wire import ObstacleReport

EVIDENCE_KEPT = 256
"""Reports with points kept between two drains: 13 s of a 20 Hz sensor, all its memory while
the vehicle is on the ground or holding."""


class Received(NamedTuple):
    """A message for ingest: its source, bytes and arrival; a ROS 2 message also its key and
    its attachment (rmw_zenoh's sequence number)."""

    source: str
    payload: bytes
    at: float
    key: str = ""
    attachment: bytes | None = None


class Perception:
    """Ingest, tracker and point evidence; ``now`` always comes in from the caller."""

    def __init__(self, ingest: Ingest, tracker: Tracker) -> None:
        self.ingest = ingest
        self.tracker = tracker
        self.evidence: deque[Evidence] = deque(maxlen=EVIDENCE_KEPT)
        """Point evidence accepted since the last :meth:`drain_evidence` (the newest, bounded:
        nothing drains it while the companion does not fly the vehicle)."""
        self.superseded = 0
        """Accepted reports not fused because a newer one of their source came in the same batch."""

    def take(
        self, items: Iterable[tuple[str, bytes, float] | Received], now: float
    ) -> list[ObstacleReport | Rejection | None]:
        """Judge ``(source, payload, arrival)`` triples (or :class:`Received`, for a ROS 2
        message's key and attachment), each at its own arrival time, and step the tracker to
        ``now`` with the accepted ones; return every verdict."""
        received = [Received(*item) for item in items]
        verdicts = [
            self.ingest.accept(r.source, r.payload, r.at, r.key, r.attachment) for r in received
        ]
        newest: dict[str, ObstacleReport] = {}
        for v in verdicts:
            if isinstance(v, ObstacleReport):
                self.superseded += v.source in newest
                newest[v.source] = v  # accepted in sequence order: later is newer
        for r in newest.values():
            if r.points_m:
                self.evidence.append(Evidence(r.source, r.stamp_s, r.points_m))
        self.tracker.update(newest.values(), now)
        return verdicts

    def drain_evidence(self) -> list[Evidence]:
        """The point evidence that arrived since the last call (the grid remembers it)."""
        out = list(self.evidence)
        self.evidence.clear()
        return out

    def drop_source(self, source: str) -> None:
        self.ingest.drop_source(source)
        self.tracker.drop_source(source)
        kept = [e for e in self.evidence if e.source != source]
        self.evidence.clear()
        self.evidence.extend(kept)

    def status(self, now: float) -> dict[str, Any]:
        return self.ingest.status(now) | {
            "superseded": self.superseded,
            "tracks": len(self.tracker),
            "confirmed_tracks": self.tracker.confirmed_count(),
        }
