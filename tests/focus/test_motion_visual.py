"""Visual ego-motion: phase correlation on a synthetic translating texture, within 1 px."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from hybridfocus.egomotion import ImageMotion, PhaseCorrelationMotion, phase_correlate

W, H = 320, 240


@pytest.fixture(scope="module")
def world() -> np.ndarray:
    """A large smooth random texture (grey, float64) the camera slides over."""
    rng = np.random.default_rng(7)
    tex = ndimage.gaussian_filter(rng.random((H + 200, W + 200)), 2.0)
    return (tex - tex.min()) / np.ptp(tex) * 255.0


def view(world: np.ndarray, x: float, y: float) -> np.ndarray:
    """The W x H window whose top-left corner is at world (x, y), sub-pixel, as BGR uint8."""
    win = ndimage.shift(world, (-y, -x), order=3, mode="nearest")[:H, :W]
    g = np.clip(win, 0, 255).astype(np.uint8)
    return np.dstack([g, g, g])


@pytest.mark.parametrize("backend", ["numpy", "cv2"])
@pytest.mark.parametrize("downscale", [1, 2])
def test_translating_texture_within_one_pixel(world, backend, downscale):
    est = PhaseCorrelationMotion(downscale=downscale, backend=backend)
    rng = np.random.default_rng(3)
    pos = np.array([100.0, 100.0])
    assert est.update(0, view(world, *pos)).is_identity
    for k in range(1, 7):
        step = rng.uniform(-9, 9, 2)
        pos += step
        m = est.update(k, view(world, *pos))
        # the camera moved by +step, so the scene moved by -step in the image
        assert m.source == "visual" and m.confidence > 0.1
        np.testing.assert_allclose(m.shift_px, -step, atol=1.0)


def test_numpy_estimate_is_sub_pixel(world):
    a, b = view(world, 100.0, 100.0), view(world, 103.4, 98.3)
    dx, dy, resp = phase_correlate(a[..., 0].astype(float), b[..., 0].astype(float))
    assert abs(dx + 3.4) < 0.25 and abs(dy - 1.7) < 0.25 and resp > 0.1
    m = PhaseCorrelationMotion(downscale=1).estimate(a, b)
    np.testing.assert_allclose(m.shift_px, [-3.4, 1.7], atol=0.25)


def test_unrelated_frames_give_no_motion():
    rng = np.random.default_rng(0)
    est = PhaseCorrelationMotion(min_response=0.1)
    est.update(0, rng.integers(0, 256, (H, W, 3), dtype=np.uint8))
    m = est.update(1, rng.integers(0, 256, (H, W, 3), dtype=np.uint8))
    assert m.is_identity and m.source == "none" and est.last_response_ < 0.1


def test_errors_and_reset(world):
    est = PhaseCorrelationMotion()
    with pytest.raises(ValueError, match="pass image_bgr"):
        est.update(0)
    est.update(0, view(world, 0, 0))
    with pytest.raises(ValueError, match="frame size changed"):
        est.update(1, np.zeros((H // 2, W, 3), np.uint8))
    est.reset()
    assert isinstance(est.update(2, np.zeros((H // 2, W, 3), np.uint8)), ImageMotion)
    with pytest.raises(ValueError, match="backend must be one of"):
        PhaseCorrelationMotion(backend="fft")
    with pytest.raises(ValueError, match="downscale must be >= 1"):
        PhaseCorrelationMotion(downscale=0)
    with pytest.raises(ValueError, match="one shape"):
        phase_correlate(np.zeros((4, 4)), np.zeros((4, 5)))


@pytest.mark.parametrize("channels", [3, 4])
@pytest.mark.parametrize("downscale", [1, 2, 4])
def test_grey_thumbnail_matches_the_weighted_block_mean(channels, downscale):
    from hybridfocus.egomotion.visual import _gray_small

    img = np.random.default_rng(channels * 10 + downscale).integers(0, 256, (61, 83, channels), dtype=np.uint8)
    got = _gray_small(img, downscale)
    f = img[..., 0] * 0.114 + img[..., 1] * 0.587 + img[..., 2] * 0.299
    h, w = (61 // downscale) * downscale, (83 // downscale) * downscale
    want = f[:h, :w].reshape(h // downscale, downscale, w // downscale, downscale).mean(axis=(1, 3))
    assert got.shape == want.shape and got.dtype == np.float64
    assert np.abs(got - want).max() <= 0.51  # OpenCV rounds the grey to 8 bits (fixed-point weights)
