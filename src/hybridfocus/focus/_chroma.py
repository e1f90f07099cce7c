"""Chromaticity planes and the background mosaic's colour kernels (numba).

Two opponent chromaticities of a colour image's ``f`` x ``f`` block means,
``100 (R - G) / (S + 8)`` and ``50 (R + G - 2 B) / (S + 8)`` with ``S = R + G + B``: ratios to the
brightness, unchanged when a lamp or the exposure scales a pixel (the 8 grey levels keep a black
pixel's hue, which is noise, small). The kernels score and learn both planes in one pass over
the pixels, as :class:`~hybridfocus.focus.background.BackgroundMosaic` does its grey plane.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["chroma_planes", "grey_and_chroma"]

#: added to each of a block's pixels' R + G + B (grey levels)
CHROMA_EPS = 8.0


@njit(cache=True)
def _reduce(img, f, eps, grey):
    """Block means: the grey level (ITU-R 601 weights, as OpenCV's) into ``grey`` (h, w) float32
    and the two chromaticities, returned (2, h, w) float32."""
    h, w = img.shape[0] // f, img.shape[1] // f
    out = np.empty((2, h, w), np.float32)
    acc = np.zeros((w, 3), np.int32)
    n = np.float32(1.0 / (f * f))
    for i in range(h):
        acc[:] = 0
        for di in range(f):
            row = img[i * f + di]
            for j in range(w):
                for dj in range(f):
                    px = row[j * f + dj]
                    acc[j, 0] += px[0]
                    acc[j, 1] += px[1]
                    acc[j, 2] += px[2]
        for j in range(w):
            b = np.float32(acc[j, 0])
            g = np.float32(acc[j, 1])
            r = np.float32(acc[j, 2])
            grey[i, j] = (np.float32(0.114) * b + np.float32(0.587) * g + np.float32(0.299) * r) * n
            inv = np.float32(1.0) / (b + g + r + np.float32(eps * f * f))
            out[0, i, j] = np.float32(100.0) * (r - g) * inv
            out[1, i, j] = np.float32(50.0) * (r + g - np.float32(2.0) * b) * inv
    return out


def grey_and_chroma(image_bgr: np.ndarray, downscale: int) -> tuple[np.ndarray, np.ndarray]:
    """The reduced grey image and :func:`chroma_planes` of a colour image, in one pass.

    Parameters
    ----------
    image_bgr : ndarray, shape (H, W, 3), uint8
    downscale : int

    Returns
    -------
    grey : ndarray, shape (H // downscale, W // downscale), float32
        Block means of ``0.299 R + 0.587 G + 0.114 B``.
    chroma : ndarray, shape (2, H // downscale, W // downscale), float32
    """
    if image_bgr.ndim != 3 or image_bgr.shape[2] != 3 or image_bgr.dtype != np.uint8:
        raise ValueError(f"image_bgr must be (H, W, 3) uint8, got {image_bgr.shape} {image_bgr.dtype}")
    f = max(1, int(downscale))
    grey = np.empty((image_bgr.shape[0] // f, image_bgr.shape[1] // f), np.float32)
    return grey, _reduce(np.ascontiguousarray(image_bgr), f, CHROMA_EPS, grey)


def chroma_planes(image_bgr: np.ndarray, downscale: int) -> np.ndarray | None:
    """The two chromaticities (module notes) of a colour image, reduced by ``downscale``.

    Parameters
    ----------
    image_bgr : ndarray, shape (H, W, 3), uint8 (or (H, W): grey, no chroma)
    downscale : int

    Returns
    -------
    ndarray, shape (2, H // downscale, W // downscale), float32, or None for a grey image
    """
    if image_bgr.ndim != 3 or image_bgr.shape[2] != 3:
        return None
    return grey_and_chroma(image_bgr, downscale)[1]


@njit(cache=True)
def excess_into(cal, mean, dev, floors, young, excess):
    """``excess = max(excess, |cal - mean| / (max(dev, floor) young))`` over both planes, in place.

    cal, mean, dev: (2, h, w) float32; floors: (2,) float32; young, excess: (h, w) float32."""
    h, w = excess.shape
    for i in range(h):
        for j in range(w):
            e = excess[i, j]
            for p in range(2):
                s = max(dev[p, i, j], floors[p]) * young[i, j]
                v = abs(cal[p, i, j] - mean[p, i, j]) / s
                if v > e:
                    e = v
            excess[i, j] = e


@njit(cache=True)
def learn(cal, mean, dev, floors, young, rate, seen, covered, clip_k, first_dev):
    """Learn both planes' running means and deviations in place (as the grey plane's).

    Where ``covered``: a pixel ``seen`` before moves its mean and deviation by ``rate`` towards
    the frame's value and its difference (clipped at ``clip_k`` scales; ``clip_k <= 0``: no clip);
    one seen for the first time takes the value and the frame's median deviation ``first_dev[p]``."""
    h, w = rate.shape
    for i in range(h):
        for j in range(w):
            if not covered[i, j]:
                continue
            for p in range(2):
                c = cal[p, i, j]
                if seen[i, j]:
                    m = mean[p, i, j]
                    d = dev[p, i, j]
                    diff = abs(c - m)
                    if clip_k > 0:
                        diff = min(diff, clip_k * max(d, floors[p]) * young[i, j])
                    mean[p, i, j] = m + rate[i, j] * (c - m)
                    dev[p, i, j] = d + rate[i, j] * (diff - d)
                else:
                    mean[p, i, j] = c
                    dev[p, i, j] = first_dev[p]
