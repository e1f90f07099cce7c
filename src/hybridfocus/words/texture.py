"""Texture words from the local gradient structure of a thumbnail pixel (L1).

ROST's colour words say nothing about texture, and ORB words fire only where there are corners.
A texture word is a ColorBOW-like companion: one word per thumbnail pixel, placed at the same
position as the hue and intensity words, that encodes how the grey level *changes* inside the
image block the thumbnail pixel covers.

Per block, from the Sobel gradients (gx, gy) of the grey frame (after an optional Gaussian blur
that keeps sensor noise out), the structure tensor J = mean([[gx², gx·gy], [gx·gy, gy²]]) gives

* the gradient energy ``e = sqrt(J_xx + J_yy)`` (RMS gradient, grey levels per pixel), quantised
  on a log scale into ``magnitude_bins`` levels up to ``max_gradient``;
* the coherence ``c = sqrt((J_xx - J_yy)² + 4 J_xy²) / (J_xx + J_yy)`` in [0, 1] (0: isotropic
  texture, 1: a single edge direction), quantised uniformly into ``coherence_bins`` levels;
* the dominant orientation ``0.5 · atan2(2 J_xy, J_xx - J_yy)`` in ``orientation_bins`` bins over
  180 degrees (0 leaves it out).

The word is ``(magnitude · coherence_bins + coherence) · max(orientation_bins, 1) + orientation``.
Unlike the intensity word, it does not change when a region keeps its texture but takes another
mean brightness, and it tells a smooth object from a gritty seabed of the same colour.

OpenCV is imported lazily, inside :meth:`TextureWordExtractor.extract`.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import check_int, check_nonneg, check_positive
from ..types import WordObservations
from .color import thumbnail_centres_xy_px, thumbnail_shape
from .preprocess import as_bgr

__all__ = ["TextureWordExtractor"]


class TextureWordExtractor:
    """Gradient-energy / coherence (/ orientation) words, one per thumbnail pixel.

    Parameters
    ----------
    thumbnail_width : int
        Thumbnail columns, as for :class:`~hybridfocus.words.ColorWordExtractor` (32 gives
        32 x 24 blocks of 20 x 20 px at 640 x 480).
    magnitude_bins : int
        Log-spaced levels of the RMS gradient, from 0 to ``max_gradient``.
    coherence_bins : int
        Uniform levels of the structure-tensor coherence in [0, 1] (1: no coherence words).
    orientation_bins : int
        Bins of the dominant orientation over 180 degrees; 0 leaves it out.
    max_gradient : float
        RMS gradient (grey levels per pixel) of the top magnitude level; larger values clip.
    blur_sigma_px : float
        Gaussian blur of the grey frame before the gradients (0: none).

    Attributes
    ----------
    vocabulary_size : int
        ``magnitude_bins * coherence_bins * max(orientation_bins, 1)`` (256 by default).
    word_types : tuple
        ``(("texture", vocabulary_size),)``.
    """

    def __init__(
        self,
        thumbnail_width: int = 32,
        *,
        magnitude_bins: int = 16,
        coherence_bins: int = 2,
        orientation_bins: int = 8,
        max_gradient: float = 64.0,
        blur_sigma_px: float = 1.0,
    ) -> None:
        self.thumbnail_width = check_int("thumbnail_width", thumbnail_width, minimum=1)
        self.magnitude_bins = check_int("magnitude_bins", magnitude_bins, minimum=1)
        self.coherence_bins = check_int("coherence_bins", coherence_bins, minimum=1)
        self.orientation_bins = check_int("orientation_bins", orientation_bins, minimum=0)
        self.max_gradient = float(check_positive("max_gradient", max_gradient))
        self.blur_sigma_px = float(check_nonneg("blur_sigma_px", blur_sigma_px))
        self.vocabulary_size = self.magnitude_bins * self.coherence_bins * max(self.orientation_bins, 1)
        self.word_types: tuple[tuple[str, int], ...] = (("texture", self.vocabulary_size),)

    def __repr__(self) -> str:
        return (
            f"TextureWordExtractor(thumbnail_width={self.thumbnail_width}, magnitude_bins={self.magnitude_bins}, "
            f"coherence_bins={self.coherence_bins}, orientation_bins={self.orientation_bins}, "
            f"max_gradient={self.max_gradient}, blur_sigma_px={self.blur_sigma_px})"
        )

    def structure_tensor(self, image_bgr: np.ndarray) -> np.ndarray:
        """Block means of the structure tensor.

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
            BGR frame; grayscale (H, W) and BGRA (H, W, 4) uint8 are accepted too.

        Returns
        -------
        ndarray, shape (rows, cols, 3), float32
            ``J_xx, J_yy, J_xy`` per thumbnail pixel, in (grey levels per pixel)².
        """
        import cv2

        img = as_bgr(image_bgr, "image_bgr")
        h, w = img.shape[:2]
        cols, rows = thumbnail_shape(w, h, self.thumbnail_width)
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.float32)
        if self.blur_sigma_px > 0:
            gray = cv2.GaussianBlur(gray, (0, 0), self.blur_sigma_px)
        # Sobel 3x3 / 8: a central difference per pixel, smoothed across
        gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
        gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
        pairs = ((gx, gx), (gy, gy), (gx, gy))
        if (cols, rows) == (w, h):
            return np.stack([a * b for a, b in pairs], axis=-1)
        # one product image at a time, averaged down at once: stacking three full-size
        # products first costs more than the gradients themselves
        return np.stack([cv2.resize(cv2.multiply(a, b), (cols, rows), interpolation=cv2.INTER_AREA) for a, b in pairs], axis=-1)

    def words_of_tensor(self, tensor: np.ndarray) -> np.ndarray:
        """Texture word of every block.

        Parameters
        ----------
        tensor : ndarray, shape (rows, cols, 3), float32
            ``J_xx, J_yy, J_xy`` per block (:meth:`structure_tensor`).

        Returns
        -------
        ndarray, shape (rows, cols), int32
            Word ids in ``[0, vocabulary_size)``.
        """
        jxx = tensor[..., 0].astype(np.float64)
        jyy = tensor[..., 1].astype(np.float64)
        jxy = tensor[..., 2].astype(np.float64)
        energy = np.maximum(jxx + jyy, 0.0)
        rms = np.sqrt(energy)
        mag = np.floor(self.magnitude_bins * np.log1p(rms) / math.log1p(self.max_gradient))
        mag = np.clip(mag, 0, self.magnitude_bins - 1).astype(np.int64)
        diff = np.hypot(jxx - jyy, 2.0 * jxy)
        coh = np.where(energy > 1e-9, diff / np.maximum(energy, 1e-9), 0.0)
        coh = np.clip(np.floor(coh * self.coherence_bins), 0, self.coherence_bins - 1).astype(np.int64)
        word = mag * self.coherence_bins + coh
        if self.orientation_bins:
            theta = 0.5 * np.arctan2(2.0 * jxy, jxx - jyy)  # (-pi/2, pi/2]
            ori = np.floor((theta + 0.5 * math.pi) / math.pi * self.orientation_bins).astype(np.int64)
            word = word * self.orientation_bins + ori % self.orientation_bins
        return word.astype(np.int32)

    def extract(self, image_bgr: np.ndarray, stamp_ns: int) -> WordObservations:
        """Texture words of one frame.

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
            BGR frame; grayscale (H, W) and BGRA (H, W, 4) uint8 are accepted too.
        stamp_ns : int
            Frame timestamp, nanoseconds.

        Returns
        -------
        WordObservations
            One word per thumbnail pixel (row-major) at the thumbnail pixel centres
            ``((c + 0.5) W / cols, (r + 0.5) H / rows)``, the positions of the colour words.
        """
        img = as_bgr(image_bgr, "image_bgr")
        h, w = img.shape[:2]
        words = self.words_of_tensor(self.structure_tensor(img))
        rows, cols = words.shape
        xy = thumbnail_centres_xy_px(w, h, cols, rows)
        return WordObservations(words.reshape(-1), xy, stamp_ns, self.vocabulary_size, (w, h))
