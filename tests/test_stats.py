"""Bounded stream statistics (hybridfocus._stats) against numpy on all the values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus._stats import StageStats, StreamStats


@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=300))
@settings(max_examples=60, deadline=None)
def test_exact_below_capacity(values):
    s = StreamStats(capacity=512)
    for v in values:
        s.add(v)
    assert s.count == len(values)
    assert math.isclose(s.mean, float(np.mean(values)), rel_tol=1e-9, abs_tol=1e-6)
    assert s.max == max(values)
    assert math.isclose(s.quantile(0.95), float(np.quantile(values, 0.95)), rel_tol=1e-9, abs_tol=1e-9)


def test_memory_stays_bounded_and_quantiles_stay_close_over_a_long_stream():
    rng = np.random.default_rng(0)
    x = rng.gamma(2.0, 3.0, 200_000)
    s = StreamStats()  # 4096 values at most
    for v in x:
        s.add(v)
    assert len(s._kept) < 4096 and s.count == x.size
    assert math.isclose(s.mean, x.mean(), rel_tol=1e-9)
    for q in (0.5, 0.95):
        assert abs(s.quantile(q) - np.quantile(x, q)) < 0.06 * np.quantile(x, q)
    # a drift late in the stream is seen: the sample spans the whole stream, not its start
    for v in x[:50_000] + 100.0:
        s.add(v)
    assert s.quantile(0.95) > 100


def test_nan_left_out_and_stage_stats_skip_the_first_frames():
    s = StreamStats()
    for v in (1.0, math.nan, math.inf, 3.0):
        s.add(v)
    assert s.count == 2 and s.mean == 2.0
    assert math.isnan(StreamStats().mean) and math.isnan(StreamStats().quantile(0.5))
    st_ = StageStats(skip_first=2)
    for row in ({"total": 900.0}, {"total": 800.0}, {"total": 2.0}, {"total": 4.0}):
        st_.add(row)
    assert st_.count == 4 and st_.first == [{"total": 900.0}, {"total": 800.0}]
    assert st_.summary()["total"]["mean"] == 3.0
    only_first = StageStats(skip_first=2)
    only_first.add({"total": 5.0})
    assert only_first.summary()["total"]["median"] == 5.0


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 400), st.integers(0, 2**31 - 1), st.sampled_from([np.float32, np.float64]))
def test_median_is_numpys_to_the_bit(n, seed, dtype):
    from hybridfocus._stats import median

    x = np.random.default_rng(seed).normal(size=n).astype(dtype)
    x[: n // 3] = x[0]  # ties
    assert median(x) == float(np.median(x))


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 400), st.integers(0, 2**31 - 1),
       st.lists(st.floats(0, 100, allow_nan=False), min_size=1, max_size=4))
def test_percentiles_are_numpys_to_the_bit(n, seed, q):
    from hybridfocus._stats import percentiles

    x = np.random.default_rng(seed).normal(size=n) * 10.0
    x[: n // 4] = x[0]  # ties
    got = percentiles(x, tuple(q))
    want = np.percentile(x, q)
    assert got == tuple(float(v) for v in want)
    for qq in (0.0, 2.0, 50.0, 98.0, 100.0):
        assert percentiles(x, (qq,))[0] == float(np.percentile(x, qq))


def test_percentiles_refuse_empty_and_out_of_range():
    from hybridfocus._stats import percentiles

    with pytest.raises(ValueError, match="empty"):
        percentiles(np.array([]), (50.0,))
    with pytest.raises(ValueError, match=r"\[0, 100\]"):
        percentiles(np.ones(3), (101.0,))
