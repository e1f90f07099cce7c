"""Baseline focus selectors to compare the bottom-up focus against (L1, numpy only).

All have the stateful-stage shape ``update(image_bgr, stamp_ns) -> FocusPoint`` and
``reset()``:

* :class:`SpectralResidualSaliency` - Hou & Zhang (2007) spectral-residual saliency (the
  algorithm of OpenCV contrib's ``StaticSaliencySpectralResidual``, which the headless
  wheel lacks), written in numpy: the focus is the saliency peak.
* :class:`ColourRarity` - temporal colour rarity: ``-log p(colour)`` of each pixel under the
  histogram of colours seen in earlier frames; the focus is the rarest cell.
* :class:`RandomFocus` - a uniformly random point with a random score.
"""

from __future__ import annotations

import math

import numpy as np

from .._rng import check_random_state
from .._validation import check_image_bgr, check_int, check_positive
from ..geometry import grid_shape
from ..types import FocusPoint

__all__ = ["SpectralResidualSaliency", "ColourRarity", "RandomFocus", "spectral_residual", "block_mean"]


def block_mean(image: np.ndarray, factor: int) -> np.ndarray:
    """Average non-overlapping ``factor`` x ``factor`` blocks (the remainder is cropped).

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, C)
    factor : int

    Returns
    -------
    ndarray, shape (H // factor, W // factor[, C]), float32
    """
    f = int(factor)
    h, w = image.shape[:2]
    hh, ww = h // f, w // f
    x = image[: hh * f, : ww * f].astype(np.float32)
    x = x.reshape(hh, f, ww, f, *image.shape[2:])
    return x.mean(axis=(1, 3))


def _gaussian_kernel(sigma: float) -> np.ndarray:
    r = max(1, int(math.ceil(3 * sigma)))
    x = np.arange(-r, r + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    return k / k.sum()


def _separable(img: np.ndarray, k: np.ndarray) -> np.ndarray:
    r = (len(k) - 1) // 2
    p = np.pad(img, r, mode="reflect")
    out = sum(k[i] * p[i : i + img.shape[0], :] for i in range(len(k)))
    out = sum(k[i] * out[:, i : i + img.shape[1]] for i in range(len(k)))
    return out


def spectral_residual(gray: np.ndarray, blur_sigma: float = 2.5) -> np.ndarray:
    """Spectral-residual saliency of a small grey image.

    Parameters
    ----------
    gray : ndarray, shape (h, w), float
        Image, typically about 64 pixels wide.
    blur_sigma : float
        Smoothing of the saliency map, pixels of ``gray``.

    Returns
    -------
    ndarray, shape (h, w), float64
        Saliency, normalised to [0, 1].
    """
    g = np.asarray(gray, dtype=np.float64)
    if g.size == 0 or np.ptp(g) == 0:
        return np.zeros_like(g)
    f = np.fft.fft2(g)
    log_amp = np.log(np.abs(f) + 1e-9)
    phase = np.angle(f)
    residual = log_amp - _separable(log_amp, np.full(3, 1.0 / 3.0))
    sal = np.abs(np.fft.ifft2(np.exp(residual + 1j * phase))) ** 2
    sal = _separable(sal, _gaussian_kernel(blur_sigma))
    lo, hi = sal.min(), sal.max()
    return (sal - lo) / (hi - lo) if hi > lo else np.zeros_like(sal)


def _point_focus(xy: tuple[float, float], score: float, stamp_ns: int, half: float, wh: tuple[int, int]) -> FocusPoint:
    x, y = xy
    box = np.array([max(0.0, x - half), max(0.0, y - half), min(wh[0], x + half), min(wh[1], y + half)])
    return FocusPoint(xy_px=np.array([x, y]), score=float(score), source="bottom_up", stamp_ns=stamp_ns, box_xyxy_px=box)


class SpectralResidualSaliency:
    """Spectral-residual saliency peak as the focus.

    Parameters
    ----------
    width_px : int
        The grey image is block-averaged to about this width first (64 in the paper).
    blur_sigma : float
        Smoothing of the saliency map at that scale.

    Notes
    -----
    The score is the peak saliency over the mean saliency (before normalisation), a measure
    of how much one place stands out.
    """

    def __init__(self, width_px: int = 64, blur_sigma: float = 2.5) -> None:
        self.width_px = check_int("width_px", width_px, minimum=8)
        self.blur_sigma = check_positive("blur_sigma", blur_sigma)

    def reset(self) -> "SpectralResidualSaliency":
        return self

    def saliency(self, image_bgr: np.ndarray) -> tuple[np.ndarray, int]:
        """Saliency map (h, w) float64 in [0, 1] and the block factor it was computed at."""
        img = check_image_bgr("image_bgr", image_bgr)
        factor = max(1, img.shape[1] // self.width_px)
        small = block_mean(img, factor)
        gray = small @ np.array([0.114, 0.587, 0.299], np.float32)
        return spectral_residual(gray, self.blur_sigma), factor

    def update(self, image_bgr: np.ndarray, stamp_ns: int = 0) -> FocusPoint:
        sal, f = self.saliency(image_bgr)
        r, c = np.unravel_index(int(np.argmax(sal)), sal.shape)
        score = 1.0 / max(float(sal.mean()), 1e-9)  # peak (=1 after normalisation) over mean
        h, w = image_bgr.shape[:2]
        return _point_focus(((c + 0.5) * f, (r + 0.5) * f), score, stamp_ns, 16.0, (w, h))


class ColourRarity:
    """Temporal colour rarity: the cell whose colours were rarest in the frames seen before.

    Parameters
    ----------
    bins : int
        Quantisation levels per B, G, R channel (``bins**3`` colours).
    cell_size_px : int
        Rarity is averaged over cells of this size; the focus is the rarest cell's centre.
    decay : float
        Each frame the histogram is multiplied by ``decay`` before the frame's colours are
        added (1 keeps all history).
    block_px : int
        Pixels are block-averaged by this factor first (speed).
    """

    def __init__(self, bins: int = 8, cell_size_px: int = 32, decay: float = 0.98, block_px: int = 4) -> None:
        self.bins = check_int("bins", bins, minimum=2, maximum=64)
        self.cell_size_px = check_int("cell_size_px", cell_size_px, minimum=1)
        if not 0.0 < float(decay) <= 1.0:
            raise ValueError(f"decay must be in (0, 1], got {decay}")
        self.decay = float(decay)
        self.block_px = check_int("block_px", block_px, minimum=1)
        if self.cell_size_px % self.block_px:
            raise ValueError(f"cell_size_px={cell_size_px} must be a multiple of block_px={block_px}")
        self.reset()

    def reset(self) -> "ColourRarity":
        self.hist_ = np.zeros(self.bins**3, np.float64)
        return self

    def _codes(self, image_bgr: np.ndarray) -> np.ndarray:
        small = block_mean(image_bgr, self.block_px)
        q = np.clip((small * (self.bins / 256.0)).astype(np.int64), 0, self.bins - 1)
        return (q[..., 0] * self.bins + q[..., 1]) * self.bins + q[..., 2]

    def rarity(self, image_bgr: np.ndarray) -> np.ndarray:
        """Per-cell rarity, shape (rows, cols), float64 (NaN before any history)."""
        img = check_image_bgr("image_bgr", image_bgr)
        codes = self._codes(img)
        total = self.hist_.sum()
        if total == 0:
            return np.full(self._grid(img.shape), np.nan)
        nb = self.hist_.size
        p = (self.hist_[codes] + 0.5) / (total + 0.5 * nb)
        rare = -np.log(p)
        k = self.cell_size_px // self.block_px
        rows, cols = self._grid(img.shape)
        pad_r, pad_c = rows * k - rare.shape[0], cols * k - rare.shape[1]
        rare = np.pad(rare, ((0, pad_r), (0, pad_c)), mode="edge")
        return rare.reshape(rows, k, cols, k).mean(axis=(1, 3))

    def _grid(self, shape: tuple[int, ...]) -> tuple[int, int]:
        s = self.cell_size_px
        h, w = shape[0] // self.block_px * self.block_px, shape[1] // self.block_px * self.block_px
        return grid_shape((w, h), s)

    def update(self, image_bgr: np.ndarray, stamp_ns: int = 0) -> FocusPoint:
        rare = self.rarity(image_bgr)
        codes = self._codes(image_bgr)
        self.hist_ *= self.decay
        self.hist_ += np.bincount(codes.ravel(), minlength=self.hist_.size)
        if not np.isfinite(rare).any():
            return FocusPoint.none(stamp_ns)
        r, c = np.unravel_index(int(np.nanargmax(rare)), rare.shape)
        s = self.cell_size_px
        h, w = image_bgr.shape[:2]
        xy = (min((c + 0.5) * s, w - 0.5), min((r + 0.5) * s, h - 0.5))
        return _point_focus(xy, float(rare[r, c]), stamp_ns, s / 2, (w, h))


class RandomFocus:
    """A uniformly random focus point with a uniformly random score in [0, 1)."""

    def __init__(self, random_state: int | np.random.Generator | None = None) -> None:
        self.random_state = random_state
        self.reset()

    def reset(self) -> "RandomFocus":
        self._rng = check_random_state(self.random_state)
        return self

    def update(self, image_bgr: np.ndarray, stamp_ns: int = 0) -> FocusPoint:
        h, w = image_bgr.shape[:2]
        x, y = self._rng.uniform(0, w), self._rng.uniform(0, h)
        return _point_focus((x, y), float(self._rng.random()), stamp_ns, 16.0, (w, h))
