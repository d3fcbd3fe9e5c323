"""The tracks' constant-velocity Kalman filters as one bank: ``x (T, 4)``, ``P (T, 4, 4)``.

The model is filterpy's: ``F = [[I, dt I], [0, I]]`` and filterpy's
``Q_continuous_white_noise(2, dt, q, block_size=2, order_by_dim=False)``, which is
``q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]`` (white acceleration of spectral density ``q``;
Bar-Shalom, Li & Kirubarajan 2001, sec. 6.2). The steps are ``filterpy.kalman.KalmanFilter``'s,
for every track at once: ``predict`` is ``x = F x``, ``P = F P F^T + Q`` with each row's own
``dt``; ``update`` is the gain ``K = P H^T S^-1`` with ``S = H P H^T + R`` and Joseph's form
``P = (I - K H) P (I - K H)^T + K R K^T``; the gate is the squared Mahalanobis distance
``y^T S^-1 y``. ``tests/test_filter_bank.py`` checks the bank against one ``KalmanFilter`` per
track, predicted with filterpy's own ``F`` and ``Q``.

Each step is one compiled loop over the rows (``compiled.py``): the matrices are 4 x 4 and
2 x 2, and numpy's batched operations on a hundred of them cost microseconds per call in
overhead for nanoseconds of arithmetic (``benchmarks/tracking.py``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from companion.core.compiled import compiled

FloatArray = npt.NDArray[np.float64]
H_POSITION = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
H_VELOCITY = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
POSITION, VELOCITY = 0, 2
"""The first of the two states a gate compares: ``[n, e]`` or ``[vn, ve]``."""


@compiled(
    "Tuple((float64[:, ::1], float64[:, :, ::1]))"
    "(float64[:, ::1], float64[:, :, ::1], float64[::1], float64, float64)"
)
def _predicted(
    x: FloatArray, p: FloatArray, time: FloatArray, stamp: float, q: float
) -> tuple[FloatArray, FloatArray]:
    """``F x`` and ``F P F^T + Q`` per row, ``dt = max(stamp - time, 0)``. With
    ``P = [[A, B], [B^T, C]]`` by 2 x 2 blocks, ``F P`` adds ``dt`` times the lower row of
    blocks to the upper, ``(F P) F^T`` the right column to the left."""
    out_x = x.copy()
    out_p = p.copy()
    for i in range(x.shape[0]):
        dt = max(stamp - time[i], 0.0)
        if dt == 0.0:
            continue
        out_x[i, 0] += dt * x[i, 2]
        out_x[i, 1] += dt * x[i, 3]
        pi = out_p[i]
        for c in range(4):
            pi[0, c] += dt * pi[2, c]
            pi[1, c] += dt * pi[3, c]
        for r in range(4):
            pi[r, 0] += dt * pi[r, 2]
            pi[r, 1] += dt * pi[r, 3]
        low, cross, high = dt**3 / 3.0 * q, dt**2 / 2.0 * q, dt * q
        for k in range(2):
            pi[k, k] += low
            pi[k, k + 2] += cross
            pi[k + 2, k] += cross
            pi[k + 2, k + 2] += high
    return out_x, out_p


@compiled(
    "void(float64[:, ::1], float64[:, :, ::1], int64[::1], float64[:, ::1], float64[:, :, ::1],"
    " float64[:, ::1])"
)
def _update(
    x: FloatArray,
    p: FloatArray,
    rows: npt.NDArray[np.int64],
    z: FloatArray,
    r: FloatArray,
    h: FloatArray,
) -> None:
    """filterpy's ``update(z, R, H)`` on each of ``rows`` in place: the gain from the 2 x 2
    ``S``'s own inverse, then Joseph's form."""
    pht = np.empty((4, 2))
    gain = np.empty((4, 2))
    i_kh = np.empty((4, 4))
    half = np.empty((4, 4))
    for k in range(rows.shape[0]):
        i = rows[k]
        for a in range(4):
            for b in range(2):
                pht[a, b] = p[i, a, 0] * h[b, 0] + p[i, a, 1] * h[b, 1]
                pht[a, b] += p[i, a, 2] * h[b, 2] + p[i, a, 3] * h[b, 3]
        s00, s01, s10, s11 = r[k, 0, 0], r[k, 0, 1], r[k, 1, 0], r[k, 1, 1]
        y0, y1 = z[k, 0], z[k, 1]
        for a in range(4):
            s00 += h[0, a] * pht[a, 0]
            s01 += h[0, a] * pht[a, 1]
            s10 += h[1, a] * pht[a, 0]
            s11 += h[1, a] * pht[a, 1]
            y0 -= h[0, a] * x[i, a]
            y1 -= h[1, a] * x[i, a]
        det = s00 * s11 - s01 * s10
        for a in range(4):
            gain[a, 0] = (pht[a, 0] * s11 - pht[a, 1] * s10) / det
            gain[a, 1] = (pht[a, 1] * s00 - pht[a, 0] * s01) / det
            x[i, a] += gain[a, 0] * y0 + gain[a, 1] * y1
        for a in range(4):
            for b in range(4):
                i_kh[a, b] = (1.0 if a == b else 0.0) - gain[a, 0] * h[0, b] - gain[a, 1] * h[1, b]
        for a in range(4):
            for b in range(4):
                total = 0.0
                for c in range(4):
                    total += i_kh[a, c] * p[i, c, b]
                half[a, b] = total
        for a in range(4):
            ka0 = gain[a, 0] * r[k, 0, 0] + gain[a, 1] * r[k, 1, 0]
            ka1 = gain[a, 0] * r[k, 0, 1] + gain[a, 1] * r[k, 1, 1]
            for b in range(4):
                total = ka0 * gain[b, 0] + ka1 * gain[b, 1]
                for c in range(4):
                    total += half[a, c] * i_kh[b, c]
                p[i, a, b] = total


@compiled(
    "float64[:, ::1]"
    "(float64[:, ::1], float64[:, :, ::1], int64, float64[:, ::1], float64[:, :, ::1])"
)
def _distances(
    x: FloatArray, p: FloatArray, first: int, z: FloatArray, r: FloatArray
) -> FloatArray:
    """``y^T (C + R)^-1 y`` for every row (its states ``first, first + 1``: mean and ``C``) and
    every measurement ``(z, R)``, by the 2 x 2 inverse's entries."""
    out = np.empty((x.shape[0], z.shape[0]))
    f, g = first, first + 1
    for i in range(x.shape[0]):
        for j in range(z.shape[0]):
            a = p[i, f, f] + r[j, 0, 0]
            b = p[i, f, g] + r[j, 0, 1]
            d = p[i, g, g] + r[j, 1, 1]
            y0 = z[j, 0] - x[i, f]
            y1 = z[j, 1] - x[i, g]
            out[i, j] = (d * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / (a * d - b * b)
    return out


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
        """New rows at the end: states ``x (K, 4)`` and covariances ``p (K, 4, 4)`` at ``stamp``."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, 4)
        self.x = np.concatenate((self.x, x))
        self.P = np.concatenate((self.P, np.asarray(p, dtype=np.float64).reshape(-1, 4, 4)))
        self.time = np.concatenate((self.time, np.full(len(x), float(stamp))))

    def keep(self, rows: npt.NDArray[np.bool_]) -> None:
        """Only the rows where ``rows`` is True, in their order."""
        self.x, self.P, self.time = self.x[rows], self.P[rows], self.time[rows]

    def predicted(self, stamp: float) -> tuple[FloatArray, FloatArray]:
        """States and covariances predicted to ``stamp`` (a row already later stays put)."""
        return _predicted(self.x, self.P, self.time, float(stamp), float(self.q))

    def predict(self, stamp: float) -> None:
        """Move every row to ``stamp`` (filterpy's ``predict`` with that row's ``dt``)."""
        self.x, self.P = self.predicted(stamp)
        self.time = np.maximum(self.time, stamp)

    def update(
        self, rows: npt.NDArray[np.intp], z: FloatArray, r: FloatArray, h: FloatArray
    ) -> None:
        """filterpy's ``update(z, R, H)`` on ``rows``: measurements ``z (K, 2)``, noise
        ``r (K, 2, 2)``, one ``H (2, 4)`` for all."""
        if len(rows):
            _update(self.x, self.P, np.asarray(rows, dtype=np.int64), _c(z), _c(r), _c(h))

    def distances(self, first: int, z: FloatArray, r: FloatArray) -> FloatArray:
        """Squared Mahalanobis distances (T, D) of the states ``first, first + 1`` of every row
        (``POSITION`` or ``VELOCITY``) to the measurements ``z (D, 2)`` with noise ``r``."""
        return _distances(self.x, self.P, first, _c(z), _c(r))


def _c(a: FloatArray) -> FloatArray:
    """``a`` as the kernels take it: C-ordered, writable float64 (a broadcast is copied); as it
    is when it is that already (``np.require`` took 1.6 us to say so, five times a scan)."""
    flags = a.flags
    if a.dtype == np.float64 and flags.c_contiguous and flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")
