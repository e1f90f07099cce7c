"""The background's fused kernels give the numpy expressions' float32 results to the bit."""

import cv2
import numpy as np
import pytest

from hybridfocus.focus import _mosaic

f32 = np.float32


def _state(seed, h=37, w=53):
    rng = np.random.default_rng(seed)
    aligned = (rng.random((h, w)) * 255).astype(f32)
    mean = (aligned + rng.normal(0, 12, (h, w))).astype(f32)
    dev = np.abs(rng.normal(3, 2, (h, w))).astype(f32)
    last = (aligned + rng.normal(0, 8, (h, w))).astype(f32)
    count = rng.integers(0, 255, (h, w)).astype(np.uint8)
    seen = rng.random((h, w)) < 0.8
    covered = rng.random((h, w)) < 0.9
    flicker = (rng.random((h, w)) * 0.3).astype(f32)
    field = (0.5 + rng.random((h, w))).astype(f32)
    return aligned, mean, dev, last, count, seen, covered, flicker, field


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("lit", [False, True])
@pytest.mark.parametrize("young_views", [0.0, 1.0])
@pytest.mark.parametrize("tolerance", [0.0, 0.5])
@pytest.mark.parametrize("clip", [False, True])
def test_the_kernels_match_the_numpy_expressions(seed, lit, young_views, tolerance, clip):
    aligned, mean, dev, last, count, seen, covered, flicker, field = _state(seed)
    h, w = aligned.shape
    floor_grey, dev_med, rate_, outlier_rate, outlier_k, flicker_max, flip_grey = 2.0, f32(3.7), 0.05, 0.005, 3.0, 0.1, 11.1
    # the numpy expressions (BackgroundMosaic.update before the kernels)
    diff = np.abs(aligned - mean)
    if not lit:
        scale = np.maximum(dev, max(floor_grey, 0.5 * dev_med))
    else:
        scale = np.maximum(dev, np.maximum(floor_grey / field, np.float32(0.5 * dev_med)))
    if young_views:
        young = 1.0 + np.float32(young_views) / np.maximum(count, 1).astype(np.float32)
        scale = scale * young
    excess = diff / scale
    if tolerance:
        t = np.float32(tolerance)
        k = np.ones((3, 3), np.uint8)
        lo, hi = last + t * (cv2.erode(last, k) - last), last + t * (cv2.dilate(last, k) - last)
        flip = seen & ((aligned < lo - flip_grey) | (aligned > hi + flip_grey))
    else:
        flip = seen & (np.abs(aligned - last) > flip_grey)
    flick = np.where(covered, flicker + np.float32(rate_) * (flip - flicker), flicker)
    excess = np.where(flick > flicker_max, np.float32(0.0), excess)
    rate = np.where(excess > outlier_k, np.float32(outlier_rate), np.float32(rate_))
    raw = aligned * field
    new_mean = np.where(seen, mean + rate * (raw - mean), raw)
    c = np.float32(outlier_k) * scale if clip else diff
    new_dev = np.where(seen, dev + rate * (np.minimum(diff, c) - dev), np.float32(dev_med))
    # the kernels
    floor_px = np.full((h, w), f32(floor_grey)) if not lit else f32(floor_grey) / field
    kd, ks, ky, ke = (np.empty((h, w), f32) for _ in range(4))
    _mosaic.grey_excess(aligned, mean, dev, floor_px, f32(0.5 * dev_med), count, f32(young_views), bool(young_views),
                        kd, ks, ky, ke)
    assert np.array_equal(kd, diff) and np.array_equal(ks, scale)
    k = np.ones((3, 3), np.uint8)
    low, high = (cv2.erode(last, k), cv2.dilate(last, k)) if tolerance else (last, last)
    kf, kr = flicker.copy(), np.empty((h, w), f32)
    _mosaic.flicker_rates(aligned, last, low, high, bool(tolerance), f32(tolerance), seen, covered, kf, ke, f32(flip_grey),
                          f32(rate_), f32(flicker_max), f32(outlier_k), f32(outlier_rate), kr)
    assert np.array_equal(kf, flick) and np.array_equal(ke, excess) and np.array_equal(kr, rate)
    km, kv = np.empty((h, w), f32), np.empty((h, w), f32)
    _mosaic.learn_grey(raw, mean, dev, kd, ks, kr, seen, f32(outlier_k) if clip else f32(0.0), f32(dev_med), km, kv)
    assert np.array_equal(km, new_mean) and np.array_equal(kv, new_dev)
    assert flip.any() and (flick > flicker_max).any() and (excess > outlier_k).any()  # every branch was taken
