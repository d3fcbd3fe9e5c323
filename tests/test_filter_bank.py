"""The filter bank is filterpy's KalmanFilter, one per track, stepped all at once."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter
from hypothesis import given
from hypothesis import strategies as st

from companion.core.filter_bank import H_POSITION, H_VELOCITY, FilterBank

pytestmark = pytest.mark.own_clock

Q = 0.5


def motion(dt: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """filterpy's own constant-velocity ``F`` and white-acceleration ``Q`` over ``dt``."""
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt
    return f, np.asarray(
        Q_continuous_white_noise(dim=2, dt=dt, spectral_density=q, block_size=2, order_by_dim=False)
    )


def filters_and_bank(rng: np.random.Generator, count: int) -> tuple[list[KalmanFilter], FilterBank]:
    bank, filters = FilterBank(Q), []
    for _ in range(count):
        x = rng.normal(0.0, 5.0, 4)
        a = rng.normal(0.0, 1.0, (4, 4))
        p = a @ a.T + np.eye(4) * 0.1  # any covariance
        stamp = float(rng.uniform(0.0, 1.0))
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x, kf.P = x.copy(), p.copy()
        kf.t = stamp
        filters.append(kf)
        bank.add(x, p, stamp)
    return filters, bank


def noise(rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(0.0, 0.3, (2, 2))
    return a @ a.T + np.eye(2) * 0.01


@given(st.integers(0, 2**32 - 1), st.integers(1, 30))
def test_the_bank_steps_exactly_as_one_filterpy_filter_per_track(seed: int, count: int) -> None:
    rng = np.random.default_rng(seed)
    filters, bank = filters_and_bank(rng, count)
    stamp = 1.0
    for _ in range(5):
        stamp += float(rng.uniform(0.0, 0.5))
        for kf in filters:  # filterpy's predict, with the dt since each filter's stamp
            if stamp > kf.t:
                f, q = motion(stamp - kf.t, Q)
                kf.predict(F=f, Q=q)
                kf.t = stamp
        bank.predict(stamp)
        for h in (H_POSITION, H_VELOCITY):
            rows = np.flatnonzero(rng.random(count) < 0.6)
            z = rng.normal(0.0, 5.0, (len(rows), 2))
            r = np.stack([noise(rng) for _ in rows]) if len(rows) else np.zeros((0, 2, 2))
            for k, i in enumerate(rows):
                filters[i].update(z[k], R=r[k], H=h)
            bank.update(rows, z, r, h)
        for i, kf in enumerate(filters):
            np.testing.assert_allclose(bank.x[i], kf.x.reshape(4), rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(bank.P[i], kf.P, rtol=1e-9, atol=1e-9)


def test_prediction_without_moving_is_filterpys_predict_on_a_copy() -> None:
    rng = np.random.default_rng(3)
    filters, bank = filters_and_bank(rng, 4)
    x, p = bank.predicted(2.5)
    for i, kf in enumerate(filters):
        f, q = motion(2.5 - kf.t, Q)
        np.testing.assert_allclose(x[i], f @ kf.x.reshape(4), atol=1e-12)
        np.testing.assert_allclose(p[i], f @ kf.P @ f.T + q, atol=1e-12)
    np.testing.assert_array_equal(bank.x, np.stack([kf.x.reshape(4) for kf in filters]))


@given(st.floats(0.0, 5.0), st.floats(0.01, 10.0))
def test_the_banks_q_is_filterpys_continuous_white_noise(dt: float, q: float) -> None:
    bank = FilterBank(q)
    bank.add(np.zeros(4), np.zeros((4, 4)), 0.0)
    _, p = bank.predicted(dt)  # from a certain state the prediction's covariance is Q
    np.testing.assert_allclose(p[0], motion(dt, q)[1], rtol=1e-12, atol=1e-15)


def test_the_banks_q_is_the_white_acceleration_of_bar_shalom() -> None:
    bank = FilterBank(2.0)
    bank.add(np.zeros(4), np.zeros((4, 4)), 0.0)
    _, (q,) = bank.predicted(0.5)
    a, b, c = 0.5**3 / 3 * 2.0, 0.5**2 / 2 * 2.0, 0.5 * 2.0  # Bar-Shalom et al. 2001, 6.2
    expected = np.array([[a, 0, b, 0], [0, a, 0, b], [b, 0, c, 0], [0, b, 0, c]])
    np.testing.assert_allclose(q, expected)


def test_keep_drops_rows_and_keeps_the_order() -> None:
    rng = np.random.default_rng(1)
    _, bank = filters_and_bank(rng, 5)
    before = bank.x.copy()
    bank.keep(np.array([True, False, True, False, True]))
    np.testing.assert_array_equal(bank.x, before[[0, 2, 4]])
    assert len(bank) == 3
