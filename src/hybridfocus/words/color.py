"""Hue and intensity words from a small HSV thumbnail, as ROST's ColorBOW (L1).

The frame is shrunk (area interpolation) to a thumbnail ``thumbnail_width`` columns wide, the
height scaled to keep the aspect ratio, and converted to HSV (OpenCV 8-bit: H in 0..179,
V in 0..255). Every thumbnail pixel gives one hue word (its H) and one intensity word (its V),
both placed at the centre of that thumbnail pixel in full-resolution coordinates.
"""

from __future__ import annotations

import numpy as np

from .._validation import check_int
from ..types import WordObservations
from .base import clip_xy_px
from .preprocess import as_bgr

__all__ = ["ColorWordExtractor", "HUE_BINS", "INTENSITY_BINS", "thumbnail_shape", "thumbnail_centres_xy_px"]

#: OpenCV 8-bit hue range 0..179.
HUE_BINS = 180
#: 8-bit value (brightness) range 0..255.
INTENSITY_BINS = 256


def thumbnail_shape(width: int, height: int, thumbnail_width: int) -> tuple[int, int]:
    """``(columns, rows)`` of the thumbnail of a ``width`` x ``height`` frame.

    The thumbnail is ``min(thumbnail_width, width)`` columns wide (frames are never enlarged)
    and ``round(height * columns / width)`` rows high, at least 1 and at most ``height``.
    """
    cols = min(thumbnail_width, width)
    rows = int(round(height * cols / width))
    return cols, min(max(rows, 1), height)


def thumbnail_centres_xy_px(width: int, height: int, cols: int, rows: int) -> np.ndarray:
    """Full-resolution positions of the thumbnail pixel centres, row-major.

    Returns
    -------
    ndarray, shape (rows * cols, 2), float32
        ``((c + 0.5) width / cols, (r + 0.5) height / rows)``, clipped inside the frame.
    """
    grid = np.empty((rows, cols, 2), np.float32)
    grid[:, :, 0] = ((np.arange(cols, dtype=np.float64) + 0.5) * (width / cols))[None, :]
    grid[:, :, 1] = ((np.arange(rows, dtype=np.float64) + 0.5) * (height / rows))[:, None]
    return clip_xy_px(grid.reshape(-1, 2), width, height)


class ColorWordExtractor:
    """Hue and intensity words of a thumbnail.

    Parameters
    ----------
    thumbnail_width : int
        Thumbnail columns (ROST: 32, giving 32 x 24 at 4:3).
    hue : bool
        Emit hue words (ids ``[0, 180)``).
    intensity : bool
        Emit intensity words (ids after the hue words, ``[180, 436)`` with both on).

    Attributes
    ----------
    vocabulary_size : int
        180 * hue + 256 * intensity.
    word_types : tuple
        ``(("hue", 180), ("intensity", 256))`` for the enabled types, in id order.
    """

    def __init__(self, thumbnail_width: int = 32, *, hue: bool = True, intensity: bool = True) -> None:
        self.thumbnail_width = check_int("thumbnail_width", thumbnail_width, minimum=1)
        if not (hue or intensity):
            raise ValueError("ColorWordExtractor needs hue=True or intensity=True (or both)")
        self.hue = bool(hue)
        self.intensity = bool(intensity)
        types = []
        if self.hue:
            types.append(("hue", HUE_BINS))
        if self.intensity:
            types.append(("intensity", INTENSITY_BINS))
        self.word_types: tuple[tuple[str, int], ...] = tuple(types)
        self.vocabulary_size = sum(n for _, n in types)

    def __repr__(self) -> str:
        return f"ColorWordExtractor(thumbnail_width={self.thumbnail_width}, hue={self.hue}, intensity={self.intensity})"

    def thumbnail_hsv(self, image_bgr: np.ndarray) -> np.ndarray:
        """HSV thumbnail of a frame, shape (rows, cols, 3), uint8 (H 0..179, S, V 0..255)."""
        import cv2

        img = as_bgr(image_bgr, "image_bgr")
        h, w = img.shape[:2]
        cols, rows = thumbnail_shape(w, h, self.thumbnail_width)
        thumb = img if (cols, rows) == (w, h) else cv2.resize(img, (cols, rows), interpolation=cv2.INTER_AREA)
        return cv2.cvtColor(thumb, cv2.COLOR_BGR2HSV)

    def extract(self, image_bgr: np.ndarray, stamp_ns: int) -> WordObservations:
        """Hue and intensity words of one frame.

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
            BGR frame; grayscale (H, W) and BGRA (H, W, 4) uint8 are accepted too.
        stamp_ns : int
            Frame timestamp, nanoseconds.

        Returns
        -------
        WordObservations
            All hue words (row-major over the thumbnail), then all intensity words, at the
            thumbnail pixel centres ``((c + 0.5) W / cols, (r + 0.5) H / rows)``.
        """
        hsv = self.thumbnail_hsv(image_bgr)
        h, w = image_bgr.shape[:2]
        rows, cols = hsv.shape[:2]
        xy_one = thumbnail_centres_xy_px(w, h, cols, rows)
        ids = []
        offset = 0
        if self.hue:
            # 8-bit HSV hue is 0..179; min() guards against any future rounding to 180.
            ids.append(np.minimum(hsv[:, :, 0].reshape(-1), HUE_BINS - 1).astype(np.int32))
            offset = HUE_BINS
        if self.intensity:
            ids.append(hsv[:, :, 2].reshape(-1).astype(np.int32) + offset)
        xy = np.concatenate([xy_one] * len(ids)) if len(ids) > 1 else xy_one
        return WordObservations(np.concatenate(ids), xy, stamp_ns, self.vocabulary_size, (w, h))
