"""A registered background of the places seen, per cell (numpy + OpenCV): the third novelty channel.

:class:`~hybridfocus.focus.change.AlignedChange` compares a frame with the previous one, so a
thing that *appears* and then stays still changes its place's pixels once: one frame later it is
old news to the change channel, and the words may not single it out (a camouflaged object).
:class:`BackgroundMosaic` compares a frame with what each place looked like *before*: a running
mean of the grey image in the registered common frame (a mosaic), with each pixel's running mean
absolute deviation, so the difference is measured in units of how much that pixel usually varies
(the texture of a seabed under a residual misregistration varies; flat sand does not). A pixel
far outside its usual range is learnt a hundred times slower, so what appeared stays new for
tens of frames while the rest of the place keeps up with slow changes of light; a pixel that
flips often from frame to frame (something swinging or flickering there) scores nothing, so what
always moves at a place is not new.

Registration. The pipeline's accumulated image shift places a frame in the mosaic to the nearest
pixel; the residual -- a sub-pixel shift, and the rotation and zoom a shift does not model (a
vehicle's heading and altitude sway) -- is an affine warp fitted by OpenCV's ECC
(:func:`cv2.findTransformECC`, Evangelidis & Psarakis 2008) between the mosaic's view of the
place and the frame, started from the previous frame's residual, so that a few iterations suffice.

The mosaic lives on a torus of ``canvas_px`` reduced pixels a side (a place that far away shares
its pixels with another: by then the camera has long forgotten it).
"""

from __future__ import annotations

import numpy as np

from .._validation import check_int
from .change import cell_means

__all__ = ["BackgroundMosaic"]


class BackgroundMosaic:
    """Per-cell difference of a frame from the registered background of its places.

    Parameters
    ----------
    cell_size_px : int
        Cell edge in full-resolution pixels (the topic model's cells).
    downscale : int
        Factor of the reduced grey images the mosaic holds (the change channel's).
    rate : float
        Weight of a new frame in a pixel's running mean and deviation (0 < rate <= 1).
    outlier_rate : float
        The weight where the pixel lies more than ``outlier_k`` deviations from its mean: what
        appeared is got used to ``rate / outlier_rate`` times slower.
    outlier_k : float
        Deviations (in units of the pixel's running mean absolute deviation) beyond which a
        pixel is an outlier.
    floor_grey : float
        Smallest deviation a pixel's difference is divided by, grey levels (also at least half
        the frame's median deviation): a pixel of flat sand is not judged by its near-zero noise.
    ecc_iterations : int
        ECC iterations per frame for the residual affine warp; started from the last frame's, it
        has little left to find, so one step a frame tracks it (1 did as well as 3 and 10 on
        development scenes, at 0.6 ms an iteration); 0: the shift alone.
    canvas_px : int
        Side of the torus, reduced pixels.
    flicker_max : float
        A pixel *flips* when it differs by more than ``outlier_k`` times the frame's median
        deviation from what it showed the last time it was seen; where the running fraction of frames it flipped in (the same
        ``rate``) exceeds this, it scores 0: something swings or flickers there all the time
        (one object passing by flips a pixel twice).

    Notes
    -----
    ``update(grey, origin_px)`` takes the reduced grey image (float32) and the frame's origin in
    the common frame (a pixel x of the frame is at x + origin), full-resolution pixels, as the
    pipeline accumulates it.
    """

    def __init__(self, cell_size_px: int = 32, downscale: int = 4, rate: float = 0.05, outlier_rate: float = 0.005,
                 outlier_k: float = 3.0, floor_grey: float = 2.0, ecc_iterations: int = 1,
                 canvas_px: int = 1024, flicker_max: float = 0.1) -> None:
        self.cell_size_px = check_int("cell_size_px", cell_size_px, minimum=1)
        self.downscale = check_int("downscale", downscale, minimum=1)
        self.ecc_iterations = check_int("ecc_iterations", ecc_iterations, minimum=0)
        self.canvas_px = check_int("canvas_px", canvas_px, minimum=64)
        for name, v, lo in (("rate", rate, 0.0), ("outlier_rate", outlier_rate, 0.0)):
            if not (lo < float(v) <= 1.0):
                raise ValueError(f"{name} must be in (0, 1], got {v}")
        for name, v in (("outlier_k", outlier_k), ("floor_grey", floor_grey)):
            if not (np.isfinite(float(v)) and float(v) > 0):
                raise ValueError(f"{name} must be a positive number, got {v}")
        self.rate, self.outlier_rate = float(rate), float(outlier_rate)
        self.outlier_k, self.floor_grey = float(outlier_k), float(floor_grey)
        if not 0.0 < float(flicker_max) <= 1.0:
            raise ValueError(f"flicker_max must be in (0, 1], got {flicker_max}")
        self.flicker_max = float(flicker_max)
        self.reset()

    def reset(self) -> "BackgroundMosaic":
        """Forget every place."""
        n = self.canvas_px
        self._mean = np.zeros((n, n), np.float32)
        self._dev = np.zeros((n, n), np.float32)
        self._seen = np.zeros((n, n), bool)
        self._last = np.zeros((n, n), np.float32)
        self._flicker = np.zeros((n, n), np.float32)
        self._shape: tuple[int, int] | None = None
        self._residual = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        self.n_registered_ = 0
        return self

    def _window(self, top: int, left: int, h: int, w: int):
        """Index of the canvas window (views when it does not wrap)."""
        n = self.canvas_px
        top, left = top % n, left % n
        if top + h <= n and left + w <= n:
            return np.s_[top:top + h, left:left + w]
        return np.ix_((np.arange(h) + top) % n, (np.arange(w) + left) % n)

    def _register(self, grey: np.ndarray, mean: np.ndarray, seen: np.ndarray, frac: np.ndarray, last: np.ndarray,
                  flip_grey: float):
        """The frame resampled onto the window's pixels and its coverage (affine residual by ECC)."""
        import cv2

        h, w = grey.shape
        warp = None
        if self.ecc_iterations and seen.mean() > 0.5:
            init = self._residual.copy()
            init[:, 2] -= frac
            # what moved since the last frame (under the last frame's warp) is left out of the fit:
            # the warp is the background's, not that of a thing moving over it
            pre = cv2.warpAffine(grey, init.astype(np.float32), (w, h), flags=cv2.INTER_LINEAR + cv2.WARP_INVERSE_MAP,
                                 borderMode=cv2.BORDER_REPLICATE)
            moved = cv2.dilate((np.abs(pre - last) > flip_grey).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
            fit = seen & ~moved
            if fit.sum() < 0.7 * seen.sum():  # the warp itself changed: fit on all
                fit = seen
            crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, self.ecc_iterations, 1e-4)
            try:
                # the warp maps window pixels to frame pixels: frame(W x) ~ mosaic(x)
                _, warp = cv2.findTransformECC(mean, grey, init.astype(np.float32), cv2.MOTION_AFFINE, crit,
                                               fit.astype(np.uint8), 3)
            except cv2.error:  # no convergence (a frame with no texture, a jump): the shift alone
                warp = None
        if warp is None:
            warp = np.float32([[1, 0, -frac[0]], [0, 1, -frac[1]]])
        else:
            self._residual = warp.astype(np.float64)
            self._residual[:, 2] += frac
            self.n_registered_ += 1
        flags = cv2.INTER_LINEAR + cv2.WARP_INVERSE_MAP
        aligned = cv2.warpAffine(grey, warp, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT)
        covered = cv2.warpAffine(np.ones_like(grey), warp, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT) > 0.999
        return aligned, covered

    def update(self, grey: np.ndarray, origin_px: np.ndarray | tuple[float, float] | None,
               shape: tuple[int, int] | None = None) -> np.ndarray:
        """Score a frame against its places' background, then learn it.

        Parameters
        ----------
        grey : ndarray, shape (h, w), float32
            The frame's grey image reduced by ``downscale``.
        origin_px : array-like, shape (2,), or None
            The frame's origin in the common frame, full-resolution pixels (None: 0, a fixed camera).
        shape : (int, int), optional
            (rows, cols) of the cell grid (default: from the reduced image's size).

        Returns
        -------
        ndarray, shape (rows, cols), float64
            Per cell, the mean over its pixels with a background of ``|frame - mean| / deviation``;
            NaN where less than half the cell has been seen before.
        """
        grey = np.asarray(grey, dtype=np.float32)
        if grey.ndim != 2:
            raise ValueError(f"grey must be a 2-D image, got shape {grey.shape}")
        if self._shape is not None and self._shape != grey.shape:
            self.reset()
        self._shape = grey.shape
        h, w = grey.shape
        f = self.downscale
        o = np.zeros(2) if origin_px is None else np.asarray(origin_px, dtype=np.float64).reshape(2) / f
        o_int = np.floor(o)
        frac = o - o_int
        # the first frame lands in the middle of the canvas, far from its wrap-around
        half = self.canvas_px // 2
        win = self._window(int(o_int[1]) + half, int(o_int[0]) + half, h, w)
        mean, dev, seen0, last = self._mean[win], self._dev[win], self._seen[win], self._last[win]
        sub = seen0[::2, ::2]  # the median of every fourth pixel: the frame's usual deviation, at a quarter of the cost
        dev_med = float(np.median(dev[::2, ::2][sub])) if sub.any() else 4.0
        # a pixel *flips* when it changes by more than this since it was last seen (against the
        # frame's usual deviation, not the pixel's, which a pixel that swings or flickers inflates)
        flip_grey = self.outlier_k * max(self.floor_grey, dev_med)
        aligned, covered = self._register(grey, mean, seen0, frac, last, flip_grey)
        seen = seen0 & covered
        diff = np.abs(aligned - mean)
        scale = np.maximum(dev, max(self.floor_grey, 0.5 * dev_med))
        excess = diff / scale
        # a pixel that flips often between frames (a thing swinging or flickering at the place, a
        # fan, a plant in the current) is no evidence of anything new, however far from its mean
        flip = seen & (np.abs(aligned - last) > flip_grey)
        flicker = self._flicker[win]
        flicker = np.where(covered, flicker + np.float32(self.rate) * (flip - flicker), flicker)
        excess = np.where(flicker > self.flicker_max, np.float32(0.0), excess)
        s = max(1, self.cell_size_px // self.downscale)
        if shape is None:
            shape = (-(-h * self.downscale // self.cell_size_px), -(-w * self.downscale // self.cell_size_px))
        score = cell_means(excess, seen, s, shape, min_fraction=0.5)
        rate = np.where(excess > self.outlier_k, np.float32(self.outlier_rate), np.float32(self.rate))
        new_mean = np.where(seen, mean + rate * (aligned - mean), aligned)
        new_dev = np.where(seen, dev + rate * (diff - dev), np.float32(dev_med))
        self._mean[win] = np.where(covered, new_mean, mean)
        self._dev[win] = np.where(covered, new_dev, dev)
        self._seen[win] = seen0 | covered
        self._last[win] = np.where(covered, aligned, last)
        self._flicker[win] = flicker
        return score
