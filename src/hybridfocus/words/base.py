"""The word-extractor protocol and helpers shared by the extractors (L1)."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ..types import WordObservations

__all__ = ["WordExtractor", "clip_xy_px"]


@runtime_checkable
class WordExtractor(Protocol):
    """Anything that turns a frame into visual words.

    Attributes
    ----------
    vocabulary_size : int
        Size of the extractor's word-id space; ids lie in ``[0, vocabulary_size)``.
    word_types : tuple of (str, int)
        ``(name, size)`` of the consecutive id ranges, e.g. ``(("hue", 180), ("intensity", 256))``.
    """

    vocabulary_size: int
    word_types: tuple[tuple[str, int], ...]

    def extract(self, image_bgr: np.ndarray, stamp_ns: int) -> WordObservations:
        """Words of one frame.

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
            BGR frame (grayscale (H, W) and BGRA (H, W, 4) uint8 are converted).
        stamp_ns : int
            Frame timestamp, nanoseconds.
        """
        ...


def clip_xy_px(xy_px: np.ndarray, width: int, height: int) -> np.ndarray:
    """Clip positions into ``[0, width) x [0, height)`` in place and return them.

    Parameters
    ----------
    xy_px : ndarray, shape (n, 2), float32
    width, height : int
        Image size in pixels.
    """
    top_x = np.nextafter(np.float32(width), np.float32(0))
    top_y = np.nextafter(np.float32(height), np.float32(0))
    np.clip(xy_px[:, 0], 0, top_x, out=xy_px[:, 0])
    np.clip(xy_px[:, 1], 0, top_y, out=xy_px[:, 1])
    return xy_px


def empty_observations(stamp_ns: int, vocabulary_size: int, image_wh: tuple[int, int]) -> WordObservations:
    """A frame without words."""
    return WordObservations(
        np.zeros(0, np.int32), np.zeros((0, 2), np.float32), stamp_ns, vocabulary_size, image_wh
    )
