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

A track's life is a row of columns (``LIFE``) beside its filter's row of the bank, so a scan's
bookkeeping is one compiled pass over every track, as its filtering is numpy's: with a hundred
tracks, a Python object per track cost more than the filters (``benchmarks/tracking.py``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
import numpy.typing as npt
from pydantic import Field
from scipy.optimize import linear_sum_assignment

from companion.core.compiled import compiled
from companion.core.filter_bank import H_POSITION, H_VELOCITY, POSITION, VELOCITY, FilterBank
from companion.core.section import Section
from companion.core.types import TrackEstimate, Tracks
from companion.core.wire import DetectedObject, ObstacleReport

FloatArray = npt.NDArray[np.float64]
NOT_ALLOWED = 1e12
SAME_OBJECT_IOU = 0.5
"""A new detection overlapping a track's footprint this much (intersection over union) is that
object seen again (a detection of it the gate refused), not another."""
LIFE = np.dtype(
    [
        ("id", np.int64),
        ("born", np.float64),
        ("last_update", np.float64),
        ("hits", np.int64),
        ("confirmed", np.bool_),
        ("window", np.int64),  # the hits of the last N scans of its sources, newest in bit 0
        ("scans", np.int64),  # how many scans the window holds so far (at most N)
        ("size", np.float64, (2,)),
        ("circle", np.bool_),  # a circle footprint (of diameter its first size), else a box
    ]
)
"""A track's life, one row per track, row ``i`` beside the bank's filter ``i``."""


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


COLUMNS = 12
"""An object's numbers as :meth:`Tracker._measurements` lays them out: its position, its
noise's four entries, its velocity (zero when none was reported), its size, then whether it
reported a velocity and whether it is a circle (1.0 or 0.0)."""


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
    circle: npt.NDArray[np.bool_]
    """(D,): a ``circle`` footprint, else a ``box``"""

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


class Track(NamedTuple):
    """One track's identity and life as it is now (its filter is its row of the bank)."""

    id: int
    size_m: tuple[float, float]
    shape: str
    born: float
    last_update: float
    hits: int
    confirmed: bool
    sources: frozenset[str]


class Tracker:
    """Holds the tracks; ``step`` feeds reports in stamp order and returns them predicted to now."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self.bank = FilterBank(self.config.process_noise)
        """Row ``i`` is the filter of track ``i``."""
        self.life = np.zeros(0, dtype=LIFE)
        """Row ``i`` is the life of track ``i``."""
        self.sources: list[tuple[str, ...]] = []
        """The sources that have seen each track, sorted."""
        self._position_noise = np.eye(2) * self.config.measurement_sigma_m**2
        self._velocity_noise = np.eye(2) * self.config.velocity_sigma_mps**2
        self._next_id = 1
        self.not_started = 0
        """Detections that would have started a track beyond ``max_tracks``."""

    def __len__(self) -> int:
        return len(self.life)

    @property
    def tracks(self) -> list[Track]:
        """Every track's identity and life, as it is now."""
        life = self.life
        return [
            Track(
                i,
                (s[0], s[1]),
                "circle" if circle else "box",
                born,
                last,
                hits,
                confirmed,
                frozenset(sources),
            )
            for i, s, circle, born, last, hits, confirmed, sources in zip(
                life["id"].tolist(),
                life["size"].tolist(),
                life["circle"].tolist(),
                life["born"].tolist(),
                life["last_update"].tolist(),
                life["hits"].tolist(),
                life["confirmed"].tolist(),
                self.sources,
                strict=True,
            )
        ]

    def confirmed_count(self) -> int:
        return int(self.life["confirmed"].sum())

    def step(self, reports: Iterable[ObstacleReport], now: float) -> list[TrackEstimate]:
        self.update(reports, now)
        return self.estimates(now)

    def update(self, reports: Iterable[ObstacleReport], now: float) -> None:
        """``step`` without the estimates: the daemon's tick asks for them once, after the
        reports (building them here too was 1.3 % of a lockstep forest flight)."""
        for report in sorted(reports, key=lambda r: r.stamp_s):
            # a points-only scan with no track has nothing to fuse and no track to miss; its
            # scan was 0.2 ms of empty arrays, for each report of a sensor that sends points
            if report.objects or len(self.life):
                self._scan(report)
        self._keep(now - self.life["last_update"] <= self.config.delete_after_s)

    def predicted(self, now: float) -> Tracks:
        """Every track predicted to ``now``, as the table the planner paints; the filters
        themselves are not moved. The bank's prediction, for every track at once (the planner
        asks for this every tick); the lives copied, for the tracker goes on changing its own."""
        n, life = len(self.life), self.life
        if not n:  # a map's flight, every tick: the bank's kernel and a dozen copies of nothing
            return Tracks.none(now)
        x, p = self.bank.predicted(now)
        return Tracks(
            now,
            life["id"].copy(),
            x[:, :2],
            x[:, 2:],
            p,
            life["size"].copy(),
            life["circle"].copy(),
            life["confirmed"].copy(),
            now - life["born"],
            life["hits"].copy(),
            tuple(self.sources),
            np.zeros((n, 2)),
            np.zeros(n, dtype=np.bool_),
        )

    def estimates(self, now: float) -> list[TrackEstimate]:
        """:meth:`predicted`, a named tuple a track."""
        return self.predicted(now).estimates()

    def drop_source(self, source: str) -> None:
        """Forget ``source``: tracks only it saw are deleted at once."""
        self.sources = [tuple(s for s in seen if s != source) for seen in self.sources]
        self._keep(np.array([bool(seen) for seen in self.sources], dtype=np.bool_))

    def _keep(self, keep: npt.NDArray[np.bool_]) -> None:
        """Only the tracks (their lives and filters) where ``keep`` is True."""
        if keep.all():
            return
        self.life = self.life[keep]
        self.sources = [s for s, k in zip(self.sources, keep.tolist(), strict=True) if k]
        self.bank.keep(keep)

    # -- one scan ----------------------------------------------------------------------------

    def _measurements(self, objects: Sequence[DetectedObject]) -> Measurements:
        """Positions (and velocities, when reported) with their noise: every object's numbers
        in one list, then one array, ``COLUMNS`` wide (a forest scan's 31 objects: a list for
        each column took 50 us, this 33; filled a row at a time, the noise alone was 40 % of
        the scan's start)."""
        default, still = self._position_noise.ravel().tolist(), (0.0, 0.0)
        values: list[float] = []
        extend = values.extend
        for o in objects:
            covariance, velocity = o.covariance_m2, o.velocity_mps
            extend(o.position_m)
            extend(default if covariance is None else (*covariance[0], *covariance[1]))
            extend(still if velocity is None else velocity)
            extend(o.size_m)
            extend((velocity is not None, o.shape == "circle"))
        rows = np.array(values, dtype=np.float64).reshape(len(objects), COLUMNS)
        return Measurements(
            np.ascontiguousarray(rows[:, 0:2]),
            rows[:, 2:6].reshape(-1, 2, 2),
            rows[:, 10] != 0.0,
            np.ascontiguousarray(rows[:, 6:8]),
            np.ascontiguousarray(rows[:, 8:10]),
            rows[:, 11] != 0.0,
        )

    def _scan(self, report: ObstacleReport) -> None:
        stamp, source = report.stamp_s, report.source
        self.bank.predict(stamp)  # an older report (from another source) is fused as if current
        m = self._measurements(report.objects)
        cost = self._gated_costs(m)
        rows = cols = np.zeros(0, dtype=np.intp)
        if cost.size:
            rows, cols = linear_sum_assignment(cost)
            allowed = cost[rows, cols] < NOT_ALLOWED
            rows, cols = rows[allowed], cols[allowed]
        self._update(rows, cols, m)
        self._refresh(rows, cols, m, source, stamp)
        fresh = np.ones(len(m), dtype=np.bool_)
        fresh[cols] = False
        self._start(np.flatnonzero(fresh), m, source, stamp)

    def _update(
        self, rows: npt.NDArray[np.intp], cols: npt.NDArray[np.intp], m: Measurements
    ) -> None:
        """The matched tracks' filters (``rows``) updated with their detections (``cols``): the
        position, then the velocity where the sensor reported one (a sequential update), all
        tracks at once."""
        if not len(rows):
            return
        self.bank.update(rows, m.position[cols], m.position_noise[cols], H_POSITION)
        moving = m.has_velocity[cols]
        if moving.any():
            noise = np.broadcast_to(self._velocity_noise, (int(moving.sum()), 2, 2))
            self.bank.update(rows[moving], m.velocity[cols[moving]], noise, H_VELOCITY)

    def _refresh(
        self,
        rows: npt.NDArray[np.intp],
        cols: npt.NDArray[np.intp],
        m: Measurements,
        source: str,
        stamp: float,
    ) -> None:
        """The matched tracks' sources, then their lives (:func:`_lived`); a tentative track
        that can no longer be confirmed is dropped."""
        for i in rows.tolist():
            if source not in self.sources[i]:
                self.sources[i] = tuple(sorted((*self.sources[i], source)))
        seeing = np.array([source in s for s in self.sources], dtype=np.bool_).reshape(-1)
        c = self.config
        w, hits, window = c.size_smoothing, c.confirm_hits, c.confirm_window
        self._keep(_lived(self.life, rows, cols, m.size, m.circle, w, stamp, seeing, hits, window))

    def _gated_costs(self, measurements: Measurements) -> FloatArray:
        """Squared Mahalanobis distances, tracks x detections; NOT_ALLOWED outside the gate."""
        if not len(self.life) or not measurements:
            return np.full((len(self.life), len(measurements)), NOT_ALLOWED)
        gate = self.config.gate_chi2
        m = measurements
        d2 = self.bank.distances(POSITION, m.position, m.position_noise)
        allowed = d2 < gate
        moving = np.flatnonzero(m.has_velocity)
        if len(moving):
            noise = np.broadcast_to(self._velocity_noise, (len(moving), 2, 2))
            v2 = self.bank.distances(VELOCITY, m.velocity[moving], noise)
            d2[:, moving] += v2
            allowed[:, moving] &= v2 < gate
        return np.where(allowed, d2, NOT_ALLOWED)

    def _outside_every_track(self, z: FloatArray, sizes: FloatArray) -> list[int]:
        """Which detections (positions ``z`` (D, 2), sizes (D, 2)) start tracks: one whose
        footprint mostly overlaps an existing track's, or one started just before it in this
        scan, is that object (intersection over union at least ``SAME_OBJECT_IOU``). A centre
        inside another's footprint is not enough: two trees that touch are two obstacles, and
        the second was never tracked (forest-s60 flew into it). Vectorised over the tracks."""
        if len(self.life):
            centres = self.bank.x[:, :2]
            same = _overlap(z, sizes, centres, self.life["size"]) >= SAME_OBJECT_IOU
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

    def _start(
        self, fresh: npt.NDArray[np.intp], m: Measurements, source: str, stamp: float
    ) -> None:
        """Tentative tracks at the detections ``fresh`` that no track took and that are not a
        track's object again (``_outside_every_track``), up to ``max_tracks``; their filters
        appended to the bank."""
        if not len(fresh):
            return
        new = fresh[self._outside_every_track(m.position[fresh], m.size[fresh])]
        room = max(self.config.max_tracks - len(self.life), 0)
        self.not_started += max(len(new) - room, 0)
        new = new[:room]
        if not len(new):
            return
        p = np.zeros((len(new), 4, 4))
        p[:, :2, :2] = m.position_noise[new]
        p[:, 2:, 2:] = np.eye(2) * self.config.initial_speed_sigma_mps**2
        p[m.has_velocity[new], 2:, 2:] = self._velocity_noise
        self.bank.add(np.concatenate((m.position[new], m.velocity[new]), axis=1), p, stamp)
        life = np.zeros(len(new), dtype=LIFE)
        life["id"] = np.arange(self._next_id, self._next_id + len(new))
        self._next_id += len(new)
        life["born"] = life["last_update"] = stamp
        life["hits"] = life["window"] = life["scans"] = 1
        life["size"] = m.size[new]
        life["circle"] = m.circle[new]
        self.life = np.concatenate((self.life, life))
        self.sources += [(source,)] * len(new)


@compiled(
    numba.boolean[::1](
        numba.from_dtype(LIFE)[::1],
        numba.intp[::1],
        numba.intp[::1],
        numba.float64[:, ::1],
        numba.boolean[::1],
        numba.float64,
        numba.float64,
        numba.boolean[::1],
        numba.int64,
        numba.int64,
    )
)
def _lived(
    life: npt.NDArray[np.void],
    rows: npt.NDArray[np.intp],
    cols: npt.NDArray[np.intp],
    size: FloatArray,
    circle: npt.NDArray[np.bool_],
    w: float,
    stamp: float,
    seeing: npt.NDArray[np.bool_],
    m: int,
    n: int,
) -> npt.NDArray[np.bool_]:
    """One scan's lives: each matched track (``rows``, by its detection ``cols``) takes the
    detection's size (smoothed by ``w``) and shape, a hit and the stamp; every window of a track
    the scan's source is ``seeing`` takes the scan's hit or miss; M of the last N scans
    confirm. Returns which to keep: confirmed, or still able to reach M. In one pass over the
    lives (a dozen numpy calls on their columns were a third of a scan)."""
    hit = np.zeros(len(life), dtype=np.bool_)
    for k in range(len(rows)):
        track, seen = life[rows[k]], cols[k]
        track.size[0] = (1 - w) * track.size[0] + w * size[seen, 0]
        track.size[1] = (1 - w) * track.size[1] + w * size[seen, 1]
        track.hits += 1
        track.last_update = stamp
        track.circle = circle[seen]
        hit[rows[k]] = True
    keep = np.empty(len(life), dtype=np.bool_)
    for i in range(len(life)):
        track = life[i]
        if seeing[i]:
            track.window = ((track.window << 1) | hit[i]) & ((1 << n) - 1)
            track.scans = min(track.scans + 1, n)
        hits, bits = 0, track.window
        while bits:
            bits &= bits - 1
            hits += 1
        track.confirmed = track.confirmed or hits >= m
        keep[i] = track.confirmed or hits + (n - track.scans) >= m
    return keep
