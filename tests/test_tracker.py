"""The filterpy tracker: covariance behaviour, following, gating, track life, crossings."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.core.tracker import Tracker, TrackerConfig
from companion.core.types import TrackEstimate, Tracks
from companion.core.wire import DetectedObject, ObstacleReport

pytestmark = pytest.mark.own_clock


def detection(n: float, e: float, sigma: float = 0.1) -> DetectedObject:
    v = sigma**2
    return DetectedObject(position_m=(n, e), size_m=(1.0, 1.0), covariance_m2=((v, 0.0), (0.0, v)))


def report(seq: int, stamp: float, *objects: DetectedObject, source: str = "s") -> ObstacleReport:
    return ObstacleReport(source=source, seq=seq, stamp_s=stamp, objects=objects)


def confirmed_tracker(n: float = 0.0, e: float = 0.0) -> Tracker:
    tracker = Tracker()
    for k in range(3):
        tracker.step([report(k, 0.1 * k, detection(n, e))], 0.1 * k)
    return tracker


coordinate = st.floats(-50.0, 50.0)


@given(
    st.lists(
        st.tuples(
            coordinate, coordinate, st.booleans(), st.none() | st.tuples(coordinate, coordinate)
        ),
        max_size=6,
    ),
    st.integers(0, 6),
)
def test_a_table_of_tracks_gives_back_its_rows_and_joins_in_order(
    rows: list[tuple[float, float, bool, tuple[float, float] | None]], cut: int
) -> None:
    estimates = [
        TrackEstimate(
            i,
            (n, e),
            (0.5, -0.5),
            np.eye(4) * (i + 1),
            (1.0, 2.0),
            "circle" if round_ else "box",
            round_,
            2.0,
            3,
            ("s", f"n{i}"),
            7.0,
            sweep,
        )
        for i, (n, e, round_, sweep) in enumerate(rows)
    ]
    table = Tracks.of(estimates[:cut], 7.0).joined(Tracks.of(estimates[cut:], 7.0))
    back = table.estimates()
    assert len(table) == len(back) == len(estimates)
    for got, want in zip(back, estimates, strict=True):
        assert got._replace(covariance=None) == want._replace(covariance=None)
        assert np.array_equal(got.covariance, want.covariance)


def test_a_table_of_tracks_stays_as_it_was_while_the_tracker_goes_on() -> None:
    tracker = Tracker()
    tracker.step([report(0, 0.0, detection(1, 2))], 0.0)
    before = tracker.predicted(0.0)
    for k in range(1, 4):
        tracker.step([report(k, 0.1 * k, detection(1.5, 2))], 0.1 * k)
    assert tracker.estimates(0.3)[0].confirmed
    (kept,) = before.estimates()
    assert (kept.hits, kept.confirmed, kept.position_m) == (1, False, (1.0, 2.0))


def test_no_track_is_an_empty_table_at_the_moment_asked() -> None:
    got, want = Tracker().predicted(2.5), Tracks.of((), 2.5)
    assert (len(got), got.stamp_s, got.sources) == (0, 2.5, ())
    for name in Tracks.__dataclass_fields__:
        column, expected = getattr(got, name), getattr(want, name)
        if isinstance(expected, np.ndarray):
            assert (column.shape, column.dtype) == (expected.shape, expected.dtype), name


def test_three_hits_confirm_a_track() -> None:
    tracker = Tracker()
    assert not tracker.step([report(0, 0.0, detection(1, 2))], 0.0)[0].confirmed
    tracker.step([report(1, 0.1, detection(1, 2))], 0.1)
    (track,) = tracker.step([report(2, 0.2, detection(1, 2))], 0.2)
    assert track.confirmed
    assert track.hits == 3


def test_a_tentative_track_that_cannot_reach_m_of_n_is_dropped() -> None:
    tracker = Tracker(TrackerConfig(confirm_hits=3, confirm_window=4))
    tracker.step([report(0, 0.0, detection(1, 2))], 0.0)
    tracker.step([report(1, 0.1)], 0.1)
    assert len(tracker.tracks) == 1
    tracker.step([report(2, 0.2)], 0.2)  # 1 hit, 2 scans left: 3 is out of reach
    assert tracker.tracks == []


def test_a_track_without_updates_is_deleted_after_its_time() -> None:
    tracker = confirmed_tracker()
    assert tracker.step([], 0.2 + 1.4)
    assert tracker.step([], 0.2 + 1.6) == []


@given(st.lists(st.floats(0.01, 2.0), min_size=1, max_size=10))
def test_covariance_stays_symmetric_psd_and_grows_without_updates(gaps: list[float]) -> None:
    tracker = confirmed_tracker()
    now, last_trace = 0.2, -np.inf
    for gap in gaps:
        now += gap
        (estimate,) = tracker.estimates(now)
        p = estimate.covariance
        np.testing.assert_allclose(p, p.T, atol=1e-12)
        assert np.linalg.eigvalsh(p).min() >= -1e-12
        assert np.trace(p) > last_trace
        last_trace = float(np.trace(p))


def test_a_constant_velocity_target_is_followed() -> None:
    rng = np.random.default_rng(4)
    tracker, errors = Tracker(), []
    for k in range(80):
        t = 0.1 * k
        truth = np.array([2.0 + 1.5 * t, -1.0 - 0.5 * t])
        noisy = truth + rng.normal(0.0, 0.1, 2)
        (est,) = tracker.step([report(k, t, detection(*noisy))], t)
        if k >= 20:
            errors.append(np.hypot(*(np.array(est.position_m) - truth)))
    assert np.sqrt(np.mean(np.square(errors))) < 0.1  # below the measurement noise
    assert est.velocity_mps == pytest.approx((1.5, -0.5), abs=0.1)


def test_gating_rejects_a_far_outlier() -> None:
    tracker = confirmed_tracker()
    before = tracker.bank.x[0].copy()
    tracker.step([report(3, 0.3, detection(15.0, 0.0))], 0.3)
    assert len(tracker.tracks) == 2  # the outlier started a tentative track of its own
    track = tracker.tracks[0]
    assert track.hits == 3
    assert abs(tracker.bank.x[0, 0] - before[0]) < 0.5


def crossing(seed: int, with_velocity: bool) -> tuple[int, int]:
    """Ids of the confirmed track nearest target A 2 s before and 2 s after a crossing."""
    rng = np.random.default_rng(seed)
    tracker, ids = Tracker(), []
    for k in range(200):
        t = 0.1 * k
        a, b = np.array([t - 10.0, 0.0]), np.array([0.0, t - 10.0])  # cross at t = 10 s, 1 m/s
        seen = [
            detection(*(p + rng.normal(0.0, 0.1, 2))).model_copy(
                update={
                    "velocity_mps": tuple(np.array(v) + rng.normal(0.0, 0.1, 2))
                    if with_velocity
                    else None
                }
            )
            for p, v in ((a, (1.0, 0.0)), (b, (0.0, 1.0)))
        ]
        estimates = [e for e in tracker.step([report(k, t, *seen)], t) if e.confirmed]
        if k in (80, 120):
            ids.append(min(estimates, key=lambda e: np.hypot(*(np.array(e.position_m) - a))).id)
    return ids[0], ids[1]


@pytest.mark.parametrize("seed", range(20))
def test_two_targets_crossing_keep_their_ids_with_reported_velocity(seed: int) -> None:
    before, after = crossing(seed, with_velocity=True)
    assert before == after


def test_dropping_a_source_deletes_the_tracks_only_it_saw() -> None:
    tracker = Tracker()
    for k in range(3):
        tracker.step(
            [
                report(k, 0.1 * k, detection(0, 0), source="a"),
                report(k, 0.1 * k, detection(0, 0), detection(30, 30), source="b"),
            ],
            0.1 * k,
        )
    assert len(tracker.tracks) == 2
    tracker.drop_source("b")
    (left,) = tracker.tracks
    assert left.sources == {"a"}
    assert tracker.bank.x[0, 0] == pytest.approx(0.0, abs=0.5)
