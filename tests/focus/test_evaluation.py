"""Hit test and AUROC."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus.focus import auroc, focus_hit


def test_focus_hit_dilation():
    m = np.zeros((100, 100), bool)
    m[40:50, 40:50] = True
    assert focus_hit(m, np.array([45.0, 45.0]))
    assert focus_hit(m, np.array([50.0 + 15.0, 45.0]))  # 15.5 px right of the last pixel centre
    assert not focus_hit(m, np.array([50.0 + 17.0, 45.0]))
    assert not focus_hit(m, np.array([50.0 + 12.0, 50.0 + 12.0]))  # diagonal: disc, not square
    assert not focus_hit(m, None)
    assert not focus_hit(np.zeros((10, 10), bool), np.array([5.0, 5.0]))
    assert not focus_hit(m, np.array([500.0, 500.0]))


@settings(max_examples=50, deadline=None)
@given(st.floats(0, 63), st.floats(0, 47), st.integers(0, 20))
def test_focus_hit_matches_brute_force(x, y, r):
    rng = np.random.default_rng(int(x * 10 + y))
    m = rng.random((48, 64)) < 0.01
    yy, xx = np.mgrid[0:48, 0:64]
    brute = bool((m & ((xx + 0.5 - x) ** 2 + (yy + 0.5 - y) ** 2 <= r * r)).any())
    assert focus_hit(m, np.array([x, y]), r) == brute


def test_auroc():
    assert auroc([2, 3], [0, 1]) == 1.0
    assert auroc([0, 1], [2, 3]) == 0.0
    assert auroc([1, 1], [1, 1]) == 0.5
    assert math.isnan(auroc([], [1]))
    rng = np.random.default_rng(0)
    p, n = rng.normal(1, 1, 200), rng.normal(0, 1, 300)
    brute = np.mean([(a > b) + 0.5 * (a == b) for a in p for b in n])
    assert auroc(p, n) == pytest.approx(brute)
