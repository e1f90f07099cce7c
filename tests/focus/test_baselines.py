"""Baseline focus selectors."""

from __future__ import annotations

import numpy as np
import pytest

from hybridfocus.focus import ColourRarity, RandomFocus, SpectralResidualSaliency, spectral_residual
from hybridfocus.focus.baselines import block_mean


def textured(rng, w=320, h=240):
    base = rng.integers(80, 120, (h, w, 1)).astype(np.uint8)
    return np.repeat(base, 3, axis=2).copy()


def test_block_mean():
    a = np.arange(16, dtype=np.float32).reshape(4, 4)
    np.testing.assert_allclose(block_mean(a, 2), [[2.5, 4.5], [10.5, 12.5]])
    assert block_mean(np.zeros((5, 7, 3)), 2).shape == (2, 3, 3)


def test_spectral_residual_finds_blob():
    g = np.random.default_rng(0).normal(0.5, 0.05, (48, 64))
    g[30:34, 10:14] = 1.0
    s = spectral_residual(g)
    assert s.shape == g.shape and s.min() == 0 and s.max() == 1
    r, c = np.unravel_index(np.argmax(s), s.shape)
    assert 26 <= r <= 38 and 6 <= c <= 18
    assert (spectral_residual(np.ones((16, 16))) == 0).all()


def test_saliency_focus_on_odd_patch():
    rng = np.random.default_rng(0)
    img = textured(rng)
    img[150:180, 60:90] = (250, 250, 250)
    f = SpectralResidualSaliency().update(img, 5)
    assert f.has_focus and f.stamp_ns == 5
    assert 40 <= f.xy_px[0] <= 110 and 130 <= f.xy_px[1] <= 200
    assert f.score > 1


def test_colour_rarity_needs_history_then_finds_new_colour():
    rng = np.random.default_rng(1)
    cr = ColourRarity()
    assert not cr.update(textured(rng)).has_focus
    for _ in range(3):
        cr.update(textured(rng))
    img = textured(rng)
    img[64:96, 160:192] = (200, 30, 30)
    f = cr.update(img, 9)
    assert f.has_focus
    assert 160 <= f.xy_px[0] < 192 and 64 <= f.xy_px[1] < 96
    plain = ColourRarity()
    for _ in range(4):
        plain.update(textured(rng))
    assert plain.update(textured(rng)).score < f.score
    with pytest.raises(ValueError, match="decay"):
        ColourRarity(decay=0)
    with pytest.raises(ValueError, match="multiple"):
        ColourRarity(cell_size_px=30, block_px=4)


def test_random_focus_reproducible_and_inside():
    img = np.zeros((100, 200, 3), np.uint8)
    a = [RandomFocus(3).update(img).xy_px for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    rf = RandomFocus(4)
    pts = np.array([rf.update(img).xy_px for _ in range(50)])
    assert (pts[:, 0] < 200).all() and (pts[:, 1] < 100).all() and (pts >= 0).all()
