"""numba kernels of the background mosaic's per-pixel arithmetic (grey plane).

Each kernel is a fused loop over the reduced image of what :class:`~.background.BackgroundMosaic`
wrote as numpy expressions, in the same float32 operations and order, so that its results are
the same to the bit (tested against those expressions): numpy 2 casts a Python number to the
array's float32 before the operation, here the callers pass float32 scalars.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def grey_excess(aligned, mean, dev, floor_px, half_med, count, young_views, use_young, diff, scale, young, excess):
    """A pixel's difference from its place's mean in its own scale: ``excess = |aligned - mean| / scale``.

    ``scale = max(dev, max(floor_px, half_med)) * young`` with ``young = 1 + young_views /
    max(count, 1)`` (1 when not ``use_young``). aligned, mean, dev, floor_px: (h, w) float32
    (``floor_px`` the noise floor per pixel); half_med, young_views: float32; count: (h, w)
    uint8. Writes ``diff``, ``scale``, ``young`` and ``excess``, (h, w) float32.
    """
    h, w = excess.shape
    one = np.float32(1.0)
    for i in range(h):
        for j in range(w):
            d = abs(aligned[i, j] - mean[i, j])
            fl = floor_px[i, j]
            if not (fl >= half_med):
                fl = half_med
            s = dev[i, j]
            if not (s >= fl):
                s = fl
            y = one
            if use_young:
                c = count[i, j]
                y = one + young_views / np.float32(c if c > 1 else 1)
                s = s * y
            diff[i, j] = d
            scale[i, j] = s
            young[i, j] = y
            excess[i, j] = d / s


@njit(cache=True)
def flicker_rates(aligned, last, low, high, tolerant, t, seen, covered, flicker, excess, flip_grey, rate, flicker_max,
                  outlier_k, outlier_rate, rates):
    """Flips, the flicker's running mean, the excess of flickering pixels zeroed, the learning rates.

    A seen pixel *flips* when it lies more than ``flip_grey`` outside ``lo..hi``, ``lo = last +
    t (low - last)`` and ``hi = last + t (high - last)`` (``tolerant``; ``low``, ``high`` the
    last view's 3x3 minimum and maximum), else when ``|aligned - last| > flip_grey``; where
    covered, ``flicker += rate (flip - flicker)``; ``excess = 0`` where ``flicker > flicker_max``;
    ``rates = outlier_rate`` where ``excess > outlier_k``, else ``rate``. Arrays (h, w) float32
    (seen, covered bool), scalars float32; ``flicker`` and ``excess`` are updated in place.
    """
    h, w = excess.shape
    zero = np.float32(0.0)
    one = np.float32(1.0)
    for i in range(h):
        for j in range(w):
            a = aligned[i, j]
            la = last[i, j]
            if tolerant:
                lo = la + t * (low[i, j] - la)
                hi = la + t * (high[i, j] - la)
                flip = seen[i, j] and (a < lo - flip_grey or a > hi + flip_grey)
            else:
                flip = seen[i, j] and abs(a - la) > flip_grey
            f = flicker[i, j]
            if covered[i, j]:
                f = f + rate * ((one if flip else zero) - f)
                flicker[i, j] = f
            e = excess[i, j]
            if f > flicker_max:
                e = zero
                excess[i, j] = e
            rates[i, j] = outlier_rate if e > outlier_k else rate


@njit(cache=True)
def learn_grey(aligned_raw, mean_raw, dev, diff, scale, rates, seen, clip_k, first_dev, new_mean, new_dev):
    """The places' next running mean and deviation (grey plane).

    Seen pixels move by their rate towards the frame's raw value and towards their difference,
    clipped at ``clip_k * scale`` (``clip_k <= 0``: no clip); first seen ones take the value and
    ``first_dev``. (h, w) float32 in, ``new_mean``, ``new_dev`` (h, w) float32 out.
    """
    h, w = new_mean.shape
    for i in range(h):
        for j in range(w):
            a = aligned_raw[i, j]
            if seen[i, j]:
                m = mean_raw[i, j]
                r = rates[i, j]
                d = diff[i, j]
                if clip_k > 0:
                    c = clip_k * scale[i, j]
                    if not (d <= c):
                        d = c
                new_mean[i, j] = m + r * (a - m)
                new_dev[i, j] = dev[i, j] + r * (d - dev[i, j])
            else:
                new_mean[i, j] = a
                new_dev[i, j] = first_dev
