"""The chromaticity planes and the colour background's kernels against slow numpy references."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus.focus._chroma import CHROMA_EPS, chroma_planes, excess_into, grey_and_chroma, learn


def _blocks(img: np.ndarray, f: int) -> np.ndarray:
    h, w = img.shape[0] // f, img.shape[1] // f
    return img[:h * f, :w * f].astype(np.float64).reshape(h, f, w, f, 3).mean(axis=(1, 3))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 4), st.integers(4, 40), st.integers(4, 40), st.integers(0, 2**31 - 1))
def test_grey_and_chroma_are_the_block_means_formulas(f, h, w, seed):
    img = np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)
    grey, chroma = grey_and_chroma(img, f)
    m = _blocks(img, f)
    b, g, r = m[..., 0], m[..., 1], m[..., 2]
    s = b + g + r + CHROMA_EPS
    np.testing.assert_allclose(grey, 0.114 * b + 0.587 * g + 0.299 * r, atol=1e-3)
    np.testing.assert_allclose(chroma[0], 100 * (r - g) / s, atol=1e-3)
    np.testing.assert_allclose(chroma[1], 50 * (r + g - 2 * b) / s, atol=1e-3)
    assert grey.dtype == chroma.dtype == np.float32 and chroma.shape == (2,) + grey.shape


def test_the_grey_is_opencvs_within_its_rounding_and_chroma_ignores_brightness():
    img = np.random.default_rng(3).integers(20, 120, (96, 128, 3), dtype=np.uint8)
    grey, chroma = grey_and_chroma(img, 4)
    ref = cv2.resize(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), (32, 24), interpolation=cv2.INTER_AREA).astype(np.float32)
    assert np.abs(grey - ref).max() <= 1.0
    brighter = chroma_planes((img.astype(np.uint16) * 2).astype(np.uint8), 4)  # a lamp twice as bright
    assert np.abs(brighter - chroma).max() < 2.5  # only the +8 in the denominator differs
    assert chroma_planes(img[..., 0], 4) is None  # a grey image has no chroma
    with pytest.raises(ValueError, match="uint8"):
        grey_and_chroma(img.astype(np.float32), 4)


def test_the_kernels_match_the_numpy_formulas():
    rng = np.random.default_rng(0)
    h, w = 12, 16
    cal = rng.normal(0, 5, (2, h, w)).astype(np.float32)
    mean = rng.normal(0, 5, (2, h, w)).astype(np.float32)
    dev = np.abs(rng.normal(0, 2, (2, h, w))).astype(np.float32)
    floors = np.array([1.0, 1.5], np.float32)
    young = (1 + rng.random((h, w))).astype(np.float32)
    excess = rng.random((h, w)).astype(np.float32) * 3
    scale = np.maximum(dev, floors[:, None, None]) * young
    want = np.maximum(excess, (np.abs(cal - mean) / scale).max(axis=0))
    excess_into(cal, mean, dev, floors, young, excess)
    np.testing.assert_allclose(excess, want, rtol=1e-5)

    rate = rng.choice([0.05, 0.005], (h, w)).astype(np.float32)
    seen, covered = rng.random((h, w)) > 0.3, rng.random((h, w)) > 0.2
    first = np.array([2.0, 3.0], np.float32)
    diff = np.minimum(np.abs(cal - mean), 3.0 * scale)
    want_mean = np.where(covered, np.where(seen, mean + rate * (cal - mean), cal), mean)
    want_dev = np.where(covered, np.where(seen, dev + rate * (diff - dev), first[:, None, None]), dev)
    learn(cal, mean, dev, floors, young, rate, seen, covered, 3.0, first)
    np.testing.assert_allclose(mean, want_mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(dev, want_dev, rtol=1e-5, atol=1e-6)
