"""The tracks' constant-velocity Kalman filters as one bank: ``x (T, 4)``, ``P (T, 4, 4)``.

The model is filterpy's: ``F = [[I, dt I], [0, I]]`` and ``Q = Q_continuous_white_noise(2, dt, q,
block_size=2, order_by_dim=False)`` (white acceleration of spectral density ``q``), built by
filterpy once per distinct ``dt``. The steps are ``filterpy.kalman.KalmanFilter``'s, for every
track at once: ``predict`` is ``x = F x``, ``P = F P F^T + Q``; ``update`` is the gain
``K = P H^T (H P H^T + R)^-1`` and Joseph's form ``P = (I - K H) P (I - K H)^T + K R K^T``.
``tests/test_filter_bank.py`` checks the bank against one ``KalmanFilter`` per track. A hundred
tracks cost one numpy pass instead of a hundred Python calls (``benchmarks/tracking.py``).
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt
from filterpy.common import Q_continuous_white_noise

FloatArray = npt.NDArray[np.float64]
H_POSITION = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
H_VELOCITY = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


@functools.lru_cache(maxsize=64)
def _motion(dt: float, q: float) -> tuple[FloatArray, FloatArray]:
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt
    noise = np.asarray(
        Q_continuous_white_noise(dim=2, dt=dt, spectral_density=q, block_size=2, order_by_dim=False)
    )
    f.setflags(write=False)
    noise.setflags(write=False)
    return f, noise


def motion(dt: float, q: float) -> tuple[FloatArray, FloatArray]:
    """``(F, Q)`` of the constant-velocity model over ``dt`` (filterpy's ``Q``), cached."""
    return _motion(float(dt), float(q))


class FilterBank:
    """The filters of ``len(self)`` tracks, row ``i`` for track ``i``; time only as arguments."""

    def __init__(self, q: float) -> None:
        self.q = q
        self.x: FloatArray = np.zeros((0, 4))
        self.P: FloatArray = np.zeros((0, 4, 4))
        self.time: FloatArray = np.zeros(0)
        """The stamp each row's state refers to [s]."""

    def __len__(self) -> int:
        return len(self.time)

    def add(self, x: FloatArray, p: FloatArray, stamp: float) -> None:
        self.x = np.concatenate((self.x, np.asarray(x, dtype=np.float64).reshape(1, 4)))
        self.P = np.concatenate((self.P, np.asarray(p, dtype=np.float64).reshape(1, 4, 4)))
        self.time = np.append(self.time, stamp)

    def keep(self, rows: npt.NDArray[np.bool_]) -> None:
        """Only the rows where ``rows`` is True, in their order."""
        self.x, self.P, self.time = self.x[rows], self.P[rows], self.time[rows]

    def predicted(self, stamp: float) -> tuple[FloatArray, FloatArray]:
        """States and covariances predicted to ``stamp`` (a row already later stays put)."""
        dt = np.maximum(stamp - self.time, 0.0)
        f = np.broadcast_to(np.eye(4), self.P.shape).copy()
        q = np.zeros_like(self.P)
        for step in np.unique(dt):
            if step > 0:
                rows = dt == step
                f[rows], q[rows] = motion(step, self.q)
        x = np.einsum("tij,tj->ti", f, self.x)
        p = f @ self.P @ f.transpose(0, 2, 1) + q
        return x, p

    def predict(self, stamp: float) -> None:
        """Move every row to ``stamp`` (filterpy's ``predict`` with that row's ``dt``)."""
        self.x, self.P = self.predicted(stamp)
        self.time = np.maximum(self.time, stamp)

    def update(
        self, rows: npt.NDArray[np.intp], z: FloatArray, r: FloatArray, h: FloatArray
    ) -> None:
        """filterpy's ``update(z, R, H)`` on ``rows``: measurements ``z (K, 2)``, noise
        ``r (K, 2, 2)``, one ``H (2, 4)`` for all."""
        if not len(rows):
            return
        x, p = self.x[rows], self.P[rows]
        ht = h.T
        s = h @ p @ ht + r  # (K, 2, 2)
        gain = p @ ht @ np.linalg.inv(s)  # (K, 4, 2)
        y = z - x @ ht  # residuals (K, 2)
        x = x + np.einsum("kij,kj->ki", gain, y)
        i_kh = np.eye(4) - gain @ h
        p = i_kh @ p @ i_kh.transpose(0, 2, 1) + gain @ r @ gain.transpose(0, 2, 1)
        self.x[rows], self.P[rows] = x, p
