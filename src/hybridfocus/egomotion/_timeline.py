"""Time lines shared by the recorded trajectories: strictly increasing times, a range check (L1)."""

from __future__ import annotations

import numpy as np

from .._validation import as_array, check_finite

__all__: list[str] = []


def _check_times(name: str, t_s: np.ndarray) -> np.ndarray:
    t = as_array(name, t_s, dtype=np.float64, ndim=1)
    if t.size < 2:
        raise ValueError(f"{name} needs at least two samples to interpolate motion, got {t.size}")
    check_finite(name, t)
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(f"{name} must increase strictly: sample {i} ({t[i]:.6f} s) is not after sample {i - 1} ({t[i - 1]:.6f} s)")
    return t


class _Timeline:
    t_s: np.ndarray
    name: str

    def _check_range(self, t: float) -> None:
        lo, hi = float(self.t_s[0]), float(self.t_s[-1])
        tol = 1e-6 + 1e-9 * max(abs(lo), abs(hi))
        if not (lo - tol <= t <= hi + tol):
            raise ValueError(
                f"{self.name} covers t = {lo:.3f} .. {hi:.3f} s, but motion at t = {t:.3f} s was asked for; "
                "record motion for the whole input (times in the frames' clock, seconds), or shorten the input"
            )

