"""Multi-target tracking: filterpy's Kalman filter per track, gated global-nearest-neighbour.

Each track is a constant-velocity filter in the horizontal plane, state ``[n, e, vn, ve]``, the
tracks' filters one bank of arrays stepped together (``companion/core/filter_bank.py``),
``F = [[I, dt I], [0, I]]`` with ``dt`` from the report stamps, and white-acceleration process
noise of spectral density ``q``: ``Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]``
(Bar-Shalom, Li & Kirubarajan 2001, sec. 6.2). A detection measures the position with the
report's covariance, else the configured sigma; a velocity the sensor reports is a second 2-D
measurement, applied as a sequential update (equal to one joint update for independent noise).

Association per report: a detection may update a track only inside its gate (squared Mahalanobis
distance ``y^T S^-1 y`` below the chi-square bound, for the position and, when reported, for the
velocity, which tells crossing targets apart); the assignment minimising the total distance
is solved globally (scipy's ``linear_sum_assignment``). Track life: tentative until ``M`` hits
in the last ``N`` scans of the sources that see it, then confirmed; deleted after
``delete_after_s`` without an update. A detection left unassigned starts a tentative track
unless its footprint mostly overlaps an existing track's. Points are not tracked. Time only comes
in as arguments.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from pydantic import Field
from scipy.optimize import linear_sum_assignment

from companion.core.filter_bank import H_POSITION, H_VELOCITY, FilterBank
from companion.core.section import Section
from companion.core.types import TrackEstimate
from companion.core.wire import DetectedObject, ObstacleReport

FloatArray = npt.NDArray[np.float64]
NOT_ALLOWED = 1e12
SAME_OBJECT_IOU = 0.5
"""A new detection overlapping a track's footprint this much (intersection over union) is that
object seen again (a detection of it the gate refused), not another."""


class TrackerConfig(Section):
    """Noise, gating and track life."""

    process_noise: float = Field(
        0.5, gt=0, description="white-acceleration spectral density q [m^2/s^3]"
    )
    measurement_sigma_m: float = Field(
        0.2, gt=0, description="position noise when a report gives no covariance [m]"
    )
    velocity_sigma_mps: float = Field(
        0.3, gt=0, description="noise of a velocity the sensor reports [m/s]"
    )
    initial_speed_sigma_mps: float = Field(
        2.0, gt=0, description="velocity uncertainty of a new track [m/s]"
    )
    gate_chi2: float = Field(
        18.4,
        gt=0,
        description="gate on the squared Mahalanobis distance (99.99 % for 2 dof: a tighter "
        "gate loses real detections over a long run and starts duplicate tracks)",
    )
    confirm_hits: int = Field(3, ge=1, description="M: hits that confirm a track")
    confirm_window: int = Field(5, ge=1, description="N: within this many scans")
    delete_after_s: float = Field(1.5, gt=0, description="a track without update dies after [s]")
    size_smoothing: float = Field(0.3, gt=0, le=1, description="weight of a new size measurement")
    max_tracks: int = Field(
        512, ge=1, le=100_000, description="tracks kept at most; beyond, detections are counted"
    )


@dataclass(frozen=True)
class Measurements:
    """One report's detections as arrays, row ``j`` for object ``j``: built in one pass, so
    the scan's arithmetic is numpy's over all of them."""

    position: FloatArray
    """(D, 2) [m]"""
    position_noise: FloatArray
    """(D, 2, 2): the report's covariance, else the configured sigma [m^2]"""
    has_velocity: npt.NDArray[np.bool_]
    """(D,): the sensor reported a velocity"""
    velocity: FloatArray
    """(D, 2), zero where none was reported [m/s]"""
    size: FloatArray
    """(D, 2) [m]"""

    def __len__(self) -> int:
        return len(self.position)


def _overlap(
    za: FloatArray, sa: FloatArray, zb: FloatArray, sb: FloatArray
) -> npt.NDArray[np.float64]:
    """Intersection over union of the axis-aligned footprints (centres ``z``, sizes ``s``),
    every one of ``a`` (A, 2) against every one of ``b`` (B, 2): (A, B)."""
    lo = np.maximum(za[:, None] - sa[:, None] / 2, zb[None] - sb[None] / 2)
    hi = np.minimum(za[:, None] + sa[:, None] / 2, zb[None] + sb[None] / 2)
    inter = np.prod(np.clip(hi - lo, 0.0, None), axis=2)
    union = np.prod(sa, axis=1)[:, None] + np.prod(sb, axis=1)[None] - inter
    return np.asarray(inter / np.maximum(union, 1e-12), dtype=np.float64)


def _mahalanobis(mean: FloatArray, cov: FloatArray, z: FloatArray, r: FloatArray) -> FloatArray:
    """``y^T (C + R)^-1 y`` for every track (mean, cov) and measurement (z, R), all 2-D."""
    a = cov[:, 0, 0, None] + r[None, :, 0, 0]  # S = C + R by its entries, (T, D) each
    b = cov[:, 0, 1, None] + r[None, :, 0, 1]
    d = cov[:, 1, 1, None] + r[None, :, 1, 1]
    y0 = z[None, :, 0] - mean[:, 0, None]
    y1 = z[None, :, 1] - mean[:, 1, None]
    return np.asarray((d * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / (a * d - b * b))


@dataclass
class Track:
    """A track's identity and life; its filter is its row of the tracker's bank."""

    id: int
    size_m: tuple[float, float]
    shape: str
    born: float
    last_update: float
    hits: int = 1
    confirmed: bool = False
    sources: set[str] = field(default_factory=set)
    window: deque[bool] = field(default_factory=deque)


class Tracker:
    """Holds the tracks; ``step`` feeds reports in stamp order and returns them predicted to now."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self.tracks: list[Track] = []
        self.bank = FilterBank(self.config.process_noise)
        """Row ``i`` is the filter of ``self.tracks[i]``."""
        self._position_noise = np.eye(2) * self.config.measurement_sigma_m**2
        self._velocity_noise = np.eye(2) * self.config.velocity_sigma_mps**2
        self._ids = itertools.count(1)
        self.not_started = 0
        """Detections that would have started a track beyond ``max_tracks``."""

    def step(self, reports: Iterable[ObstacleReport], now: float) -> list[TrackEstimate]:
        for report in sorted(reports, key=lambda r: r.stamp_s):
            self._scan(report)
        limit = self.config.delete_after_s
        self._keep([now - t.last_update <= limit for t in self.tracks])
        return self.estimates(now)

    def estimates(self, now: float) -> list[TrackEstimate]:
        """Every track predicted to ``now``; the filters themselves are not moved.

        The bank's prediction, for every track at once (the planner asks for this every tick).
        """
        if not self.tracks:
            return []
        x, p = self.bank.predicted(now)
        return [
            TrackEstimate(
                t.id,
                (n, e),
                (vn, ve),
                covariance,
                t.size_m,
                t.shape,
                t.confirmed,
                now - t.born,
                t.hits,
                tuple(sorted(t.sources)),
                now,
            )
            for t, (n, e, vn, ve), covariance in zip(self.tracks, x.tolist(), p, strict=True)
        ]

    def drop_source(self, source: str) -> None:
        """Forget ``source``: tracks only it saw are deleted at once."""
        for t in self.tracks:
            t.sources.discard(source)
        self._keep([bool(t.sources) for t in self.tracks])

    def _keep(self, keep: Sequence[bool]) -> None:
        """Only the tracks (and their filters) where ``keep`` is True."""
        self.tracks = [t for t, k in zip(self.tracks, keep, strict=True) if k]
        self.bank.keep(np.array(keep, dtype=np.bool_).reshape(-1))

    # -- one scan ----------------------------------------------------------------------------

    def _measurements(self, objects: Sequence[DetectedObject]) -> Measurements:
        """Positions (and velocities, when reported) with their noise."""
        count = len(objects)
        noise = np.broadcast_to(self._position_noise, (count, 2, 2)).copy()
        for j, o in enumerate(objects):
            if o.covariance_m2 is not None:
                noise[j] = o.covariance_m2
        velocities = [o.velocity_mps for o in objects]
        return Measurements(
            np.array([o.position_m for o in objects], dtype=np.float64).reshape(count, 2),
            noise,
            np.array([v is not None for v in velocities], dtype=np.bool_),
            np.array([v or (0.0, 0.0) for v in velocities], dtype=np.float64).reshape(count, 2),
            np.array([o.size_m for o in objects], dtype=np.float64).reshape(count, 2),
        )

    def _scan(self, report: ObstacleReport) -> None:
        stamp = report.stamp_s
        self.bank.predict(stamp)  # an older report (from another source) is fused as if current
        measurements = self._measurements(report.objects)
        cost = self._gated_costs(measurements)
        matched: dict[int, int] = {}
        if cost.size:
            rows, cols = linear_sum_assignment(cost)
            matched = {
                int(r): int(c) for r, c in zip(rows, cols, strict=True) if cost[r, c] < NOT_ALLOWED
            }
        self._update(matched, measurements)
        for i, track in enumerate(self.tracks):
            hit = i in matched
            if hit:
                self._refresh(track, report.objects[matched[i]], report.source, stamp)
            if report.source in track.sources or hit:
                track.window.append(hit)
                while len(track.window) > self.config.confirm_window:
                    track.window.popleft()
        self._judge_tentative()
        seen = set(matched.values())
        fresh = [j for j in range(len(measurements)) if j not in seen]
        if not fresh:
            return
        for k in self._outside_every_track(measurements.position[fresh], measurements.size[fresh]):
            j = fresh[k]
            if len(self.tracks) >= self.config.max_tracks:
                self.not_started += 1
                continue
            o = report.objects[j]
            self.tracks.append(self._new_track(measurements, j, o, report.source, stamp))

    def _update(self, matched: dict[int, int], measurements: Measurements) -> None:
        """The matched tracks' filters updated with their detections: the position, then the
        velocity where the sensor reported one (a sequential update), all tracks at once."""
        if not matched:
            return
        rows = np.array(sorted(matched), dtype=np.intp)
        cols = np.array([matched[int(i)] for i in rows], dtype=np.intp)
        m = measurements
        self.bank.update(rows, m.position[cols], m.position_noise[cols], H_POSITION)
        moving = m.has_velocity[cols]
        if moving.any():
            noise = np.broadcast_to(self._velocity_noise, (int(moving.sum()), 2, 2))
            self.bank.update(rows[moving], m.velocity[cols[moving]], noise, H_VELOCITY)

    def _gated_costs(self, measurements: Measurements) -> FloatArray:
        """Squared Mahalanobis distances, tracks x detections; NOT_ALLOWED outside the gate."""
        cost = np.full((len(self.tracks), len(measurements)), NOT_ALLOWED)
        if not self.tracks or not measurements:
            return cost
        x, p = self.bank.x, self.bank.P  # (T, 4), (T, 4, 4)
        gate = self.config.gate_chi2
        m = measurements
        d2 = _mahalanobis(x[:, :2], p[:, :2, :2], m.position, m.position_noise)
        allowed = d2 < gate
        moving = np.flatnonzero(m.has_velocity)
        if len(moving):
            noise = np.broadcast_to(self._velocity_noise, (len(moving), 2, 2))
            v2 = _mahalanobis(x[:, 2:], p[:, 2:, 2:], m.velocity[moving], noise)
            d2[:, moving] += v2
            allowed[:, moving] &= v2 < gate
        return np.where(allowed, d2, NOT_ALLOWED)

    def _outside_every_track(self, z: FloatArray, sizes: FloatArray) -> list[int]:
        """Which detections (positions ``z`` (D, 2), sizes (D, 2)) start tracks: one whose
        footprint mostly overlaps an existing track's, or one started just before it in this
        scan, is that object (intersection over union at least ``SAME_OBJECT_IOU``). A centre
        inside another's footprint is not enough: two trees that touch are two obstacles, and
        the second was never tracked (forest-s60 flew into it). Vectorised over the tracks."""
        if self.tracks:
            centres = self.bank.x[:, :2]
            track_sizes = np.array([t.size_m for t in self.tracks], dtype=np.float64)
            same = _overlap(z, sizes, centres, track_sizes) >= SAME_OBJECT_IOU
            candidates = np.flatnonzero(~same.any(axis=1))
        else:
            candidates = np.arange(len(z))
        started: list[int] = []
        for k in candidates:
            if started:
                j = np.array(started)
                if (
                    _overlap(z[k : k + 1], sizes[k : k + 1], z[j], sizes[j]) >= SAME_OBJECT_IOU
                ).any():
                    continue
            started.append(int(k))
        return started

    def _refresh(self, track: Track, o: DetectedObject, source: str, stamp: float) -> None:
        w = self.config.size_smoothing
        track.size_m = (
            (1 - w) * track.size_m[0] + w * o.size_m[0],
            (1 - w) * track.size_m[1] + w * o.size_m[1],
        )
        track.shape = o.shape
        track.hits += 1
        track.last_update = stamp
        track.sources.add(source)

    def _judge_tentative(self) -> None:
        """Confirm on M of N hits; drop a tentative track that can no longer reach M."""
        m, n = self.config.confirm_hits, self.config.confirm_window
        keep = []
        for t in self.tracks:
            hits = sum(t.window)
            if not t.confirmed and hits >= m:
                t.confirmed = True
            keep.append(t.confirmed or hits + (n - len(t.window)) >= m)
        self._keep(keep)

    def _new_track(
        self, m: Measurements, j: int, o: DetectedObject, source: str, stamp: float
    ) -> Track:
        """A tentative track at detection ``j``, its filter appended to the bank."""
        moving = bool(m.has_velocity[j])
        x = np.concatenate((m.position[j], m.velocity[j]))
        p = np.zeros((4, 4))
        p[:2, :2] = m.position_noise[j]
        p[2:, 2:] = (
            self._velocity_noise if moving else np.eye(2) * self.config.initial_speed_sigma_mps**2
        )
        self.bank.add(x, p, stamp)
        track = Track(next(self._ids), o.size_m, o.shape, stamp, stamp)
        track.sources.add(source)
        track.window.append(True)
        return track
