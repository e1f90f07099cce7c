"""Summary statistics of an unbounded stream in bounded memory (L0, numpy only).

A run of hours must not keep a value per frame to report its mean, median and 95th
percentile. :class:`StreamStats` keeps the count, the exact mean and maximum, and a
deterministic systematic sample for the quantiles: every ``stride``-th value, where the
stride doubles (and every other kept value is dropped) whenever ``capacity`` values are held.
The sample stays evenly spread over the whole stream, so the quantiles of a stationary stream
are those of all its values up to the sampling error of ``capacity`` values.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["StreamStats", "StageStats", "median", "percentiles"]


def median(values: np.ndarray) -> float:
    """``float(np.median(values))`` of a 1-D array without NaN, by a partial sort (about ten
    times faster for a few thousand values, the same number: the mean of the two middle values
    is taken in the array's own dtype, as numpy's).

    Parameters
    ----------
    values : ndarray, shape (n,), float
        n >= 1, no NaN.

    Returns
    -------
    float
    """
    x = np.asarray(values).ravel()
    n = x.size
    if n == 0:
        raise ValueError("median of an empty array")
    k = n // 2
    if n % 2:
        return float(np.partition(x, k)[k])
    p = np.partition(x, (k - 1, k))
    return float((p[k - 1] + p[k]) / x.dtype.type(2)) if np.issubdtype(x.dtype, np.floating) else float(np.median(x))


def percentiles(values: np.ndarray, q: tuple[float, ...]) -> tuple[float, ...]:
    """``np.percentile(values, q)`` (linear method) of a 1-D float64 array without NaN, by one
    sort and numpy's own interpolation (the same numbers, without its per-call overhead: 0.11
    against 0.01 ms for 300 values, most of a score map's colouring).

    Parameters
    ----------
    values : ndarray, shape (n,), float64
        n >= 1, no NaN.
    q : tuple of float
        Percentiles, each in [0, 100].

    Returns
    -------
    tuple of float
    """
    a = np.sort(np.asarray(values, dtype=np.float64).ravel())
    n = a.size
    if n == 0:
        raise ValueError("percentiles of an empty array")
    out = []
    for qi in q:
        if not 0.0 <= qi <= 100.0:
            raise ValueError(f"percentiles must be in [0, 100], got {qi}")
        # numpy's "linear" method: the virtual index (n - 1) q, its floor and the next, and the
        # interpolation from whichever end is nearer
        vi = (qi / 100.0) * (n - 1)
        lo = min(max(math.floor(vi), 0), n - 1)
        hi = min(lo + 1, n - 1)
        t = vi - lo
        d = a[hi] - a[lo]
        out.append(float(a[hi] - d * (1.0 - t)) if t >= 0.5 else float(a[lo] + d * t))
    return tuple(out)


class StreamStats:
    """Count, mean, max and quantiles of a stream of floats (NaN and infinities are left out).

    Parameters
    ----------
    capacity : int
        Most values kept for the quantiles (default 4096; exact below that many values).
    """

    def __init__(self, capacity: int = 4096) -> None:
        if int(capacity) < 2:
            raise ValueError(f"capacity must be >= 2, got {capacity}")
        self.capacity = int(capacity)
        self.count = 0
        self._sum = 0.0
        self.max = -math.inf
        self._kept: list[float] = []
        self._stride = 1
        self._seen = 0

    def add(self, value: float) -> None:
        v = float(value)
        if not math.isfinite(v):
            return
        self.count += 1
        self._sum += v
        self.max = max(self.max, v)
        if self._seen % self._stride == 0:
            self._kept.append(v)
            if len(self._kept) >= self.capacity:
                self._kept = self._kept[::2]
                self._stride *= 2
        self._seen += 1

    @property
    def mean(self) -> float:
        return self._sum / self.count if self.count else math.nan

    def quantile(self, q: float) -> float:
        """The ``q``-quantile (0..1) of the kept sample; NaN without values."""
        return float(np.quantile(np.asarray(self._kept), q)) if self._kept else math.nan

    def summary(self) -> dict[str, float]:
        """``{"mean", "median", "p95"}``."""
        return {"mean": self.mean, "median": self.quantile(0.5), "p95": self.quantile(0.95)}


class StageStats:
    """:class:`StreamStats` per key of per-frame dicts (stage timings), leaving out the first
    ``skip_first`` dicts when more arrive (they are kept in :attr:`first`)."""

    def __init__(self, skip_first: int = 2, capacity: int = 4096) -> None:
        self.skip_first = int(skip_first)
        self.capacity = int(capacity)
        self.first: list[dict[str, float]] = []
        self.count = 0
        self._stats: dict[str, StreamStats] = {}

    def add(self, row: dict[str, float]) -> None:
        self.count += 1
        if len(self.first) < self.skip_first:
            self.first.append(dict(row))
            return
        for k, v in row.items():
            self._stats.setdefault(k, StreamStats(self.capacity)).add(v)

    def summary(self) -> dict[str, dict[str, float]]:
        """Per key ``{"mean", "median", "p95"}``; from the first rows when there were no others."""
        if not self._stats and self.first:
            tmp = StageStats(0, self.capacity)
            for r in self.first:
                tmp.add(r)
            return tmp.summary()
        return {k: s.summary() for k, s in self._stats.items()}
