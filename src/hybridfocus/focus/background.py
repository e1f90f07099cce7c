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
The fit leaves out what moved since the last frame and what is far from its place's background
(something that appeared and stays still): fitted, they pull the warp off the background's.

Lighting. A lamp carried by the vehicle lights the view unevenly (bright where it points, dark
towards the corners), and that field moves with the camera: a place that comes in at a dark
corner and drifts to the lit middle brightens by a factor of two, and without a model of the
light every place that moves across the view looks changed. The field is estimated from the
mosaic itself (*self-calibration*): its log is a low-order polynomial of the image position,
``log L(x) = theta . phi(x)`` (the terms u, v, u^2, uv, v^2 and r^4 of the centred, normalised
image coordinates); the frame is divided by ``L`` before it is compared and learnt, and each
mosaic pixel also keeps the running mean ``phibar`` of ``phi`` over the image positions it was seen
at, with the mean's own weights. The mosaic holds raw grey levels, so a place seen now at ``x``
differs from its mean by ``theta . (phi(x) - phibar)`` in the log (plus the frame's exposure
change and noise); a ridge least-squares fit of that over the frame's inliers (every 16th pixel,
with an intercept, the ridge pulling towards the current estimate) gives ``theta``, and half of
the step is taken each frame. What the camera's motion does not reveal (a fixed camera; a
gradient along a straight path) has ``phi(x) - phibar`` near zero and is left alone by the
ridge. (Storing normalised grey levels instead fed the estimate's own error back into the
means, and the fit diverged.)

Colour. A grey image hides what differs from the seabed in hue and not in brightness: a green
bottle on blue rubble, an orange fish on sand (on the reef scenes such objects stood out by 5-30
deviations in a chroma plane and by less than one in grey). With ``chroma=True`` the mosaic also
keeps the running mean and deviation of two opponent chromaticities of the reduced colour image
(:func:`chroma_planes`: ratios to the pixel's brightness, so that the lamp's field and an exposure
change leave them alone), and a pixel's excess is the largest of its grey and its chroma excesses.
A grey input (or a grey scene) has no chroma and scores as before.

The mosaic lives on a torus of ``canvas_px`` reduced pixels a side (a place that far away shares
its pixels with another: by then the camera has long forgotten it).
"""

from __future__ import annotations

import numpy as np

from .._stats import median
from .._validation import check_int, check_nonneg, check_positive
from . import _chroma
from . import _mosaic
from ._chroma import chroma_planes
from .change import cell_means

__all__ = ["BackgroundMosaic", "chroma_planes"]

_N_TERMS = 6


def _lighting_basis(h: int, w: int) -> np.ndarray:
    """Terms of the lighting polynomial over an (h, w) image, shape (6, h, w), float32: u, v,
    u^2, uv, v^2, r^4 with u, v the pixel centre's offset from the image centre over the half width."""
    half = 0.5 * max(h, w)
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    u = (u + 0.5 - 0.5 * w) / half
    v = (v + 0.5 - 0.5 * h) / half
    r2 = u * u + v * v
    return np.stack([u, v, u * u, u * v, v * v, r2 * r2]).astype(np.float32)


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
    fit_outlier_k : float, optional
        The ECC fit also leaves out the pixels more than this many deviations (the pixel's, at
        least ``floor_grey`` and half the frame's median) from their place's mean under the
        predicted warp: a thing that appeared and then stays still has stopped moving after one
        frame, but it is not the background the mosaic holds, and fitted it pulls the warp (a
        person standing in a translating view put a zoom of 0.5-0.8 % into the residual within a
        frame and raised every cell's excess for 25 frames). None: what moved alone is left out.
    max_warp : float
        From one frame to the next the residual's linear part may change by this much (scale,
        rotation, shear: a sway or a curving path turns it by a few thousandths a frame) and the
        view's centre by ``max_jump_px``; beyond, the fit ran off (a view with little texture: a
        dish, open water) and the frame is placed by the shift alone, the residual started again
        (``n_runaway_`` counts those frames). On the stytra clip (a larva in an empty dish) the
        fit ran off by 0.24-0.48 a frame and misplaced the frames for tens of frames at a time.
        None: no guard. The guard can latch: a camera closing in on a desk (the visp clip) changed
        the residual by 0.027-0.046 in a few frames; once started again from the shift, each fit
        had the whole accumulated residual to catch up and was refused too, 65 frames in a row.
        0.05 and ``max_jump_px=2`` follow that camera, but on the simulated surveys they let
        through fits that wander (the residual's linear part up to 0.17 instead of 0.05) and cost
        the curious vehicle's time on the novel objects (docs/running.md, sixteenth round).
    max_jump_px : float
        The most the view's centre may move under the residual from one frame to the next,
        reduced pixels.
    canvas_px : int
        Side of the torus, reduced pixels.
    lighting : bool
        Estimate and divide out the camera-fixed lighting field (see the module notes).
    lighting_ridge : float
        Ridge of the lighting fit, in the units of the mean square of ``phi(x) - phibar``.
    lighting_step : float
        Fraction of each frame's correction applied (0 < step <= 1): a damped update.
    flicker_max : float
        A pixel *flips* when it differs by more than ``outlier_k`` times the frame's median
        deviation from what it showed the last time it was seen; where the running fraction of frames it flipped in (the same
        ``rate``) exceeds this, it scores 0: something swings or flickers there all the time
        (one object passing by flips a pixel twice).
    flip_tolerance_px : float
        A pixel flips only when it lies outside the range of the last view within ``t`` pixels
        (interpolated towards the 3x3 neighbourhood's minimum and maximum), ``t`` the frame's
        displacement since the last one (reduced pixels) up to this (0..1): the edges of a thin,
        contrasted thing resampled at another sub-pixel phase do not flip, and the flicker rule
        does not silence a knife or a cable that lies still; a fixed camera compares the pixel
        itself, so a thing moving slowly in its view still flips (0: always the pixel itself).
    clip_deviation : bool
        Learn a pixel's deviation from its difference clipped at ``outlier_k`` times its scale:
        an outlier's difference does not widen its own pixels' range (without the clip, what
        appeared stopped looking new in about five frames on the reef scenes).
    small_px : int
        A cell scores the larger of its mean excess and the largest mean excess over a square of
        this many full-resolution pixels inside it, so that a thing a quarter of a cell across is
        not averaged away by the rest of the cell (0: the cell mean alone).
    young_views : float
        A pixel seen ``n`` times before has its scale multiplied by ``1 + young_views / n``: the
        mean of a few views is itself uncertain, and the places that have just come in at the
        border of the view are where the frame's largest excesses sat (0: off).
    chroma : bool
        Also keep the places' colour (two chromaticity planes, see the module notes) when
        :meth:`update` is given them; a pixel's excess is the larger of grey and chroma.
    floor_chroma : float
        As ``floor_grey`` for the chromaticities (their units: :func:`chroma_planes`).

    Notes
    -----
    ``update(grey, origin_px)`` takes the reduced grey image (float32) and the frame's origin in
    the common frame (a pixel x of the frame is at x + origin), full-resolution pixels, as the
    pipeline accumulates it.
    """

    def __init__(self, cell_size_px: int = 32, downscale: int = 4, rate: float = 0.05, outlier_rate: float = 0.005,
                 outlier_k: float = 3.0, floor_grey: float = 2.0, ecc_iterations: int = 1,
                 canvas_px: int = 1024, flicker_max: float = 0.1, flip_tolerance_px: float = 0.5,
                 clip_deviation: bool = True, small_px: int = 16, young_views: float = 1.0,
                 max_warp: float | None = 0.02, fit_outlier_k: float | None = 8.0, lighting: bool = True,
                 lighting_ridge: float = 1e-2, lighting_step: float = 0.5, chroma: bool = True,
                 floor_chroma: float = 1.0, max_jump_px: float = 1.0) -> None:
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
        self.clip_deviation = bool(clip_deviation)
        self.small_px = check_int("small_px", small_px, minimum=0)
        self.young_views = check_nonneg("young_views", young_views)
        self.max_warp = None if max_warp is None else check_positive("max_warp", max_warp)
        self.max_jump_px = check_positive("max_jump_px", max_jump_px)
        self.fit_outlier_k = None if fit_outlier_k is None else check_positive("fit_outlier_k", fit_outlier_k)
        self.flip_tolerance_px = float(flip_tolerance_px)
        if not 0.0 <= self.flip_tolerance_px <= 1.0:
            raise ValueError(f"flip_tolerance_px must be in [0, 1], got {flip_tolerance_px}")
        self.lighting = bool(lighting)
        self.lighting_ridge = check_positive("lighting_ridge", lighting_ridge)
        if not 0.0 < float(lighting_step) <= 1.0:
            raise ValueError(f"lighting_step must be in (0, 1], got {lighting_step}")
        self.lighting_step = float(lighting_step)
        self.chroma = bool(chroma)
        self.floor_chroma = check_positive("floor_chroma", floor_chroma)
        self.reset()

    def reset(self) -> "BackgroundMosaic":
        """Forget every place."""
        n = self.canvas_px
        self._mean = np.zeros((n, n), np.float32)
        self._dev = np.zeros((n, n), np.float32)
        self._seen = np.zeros((n, n), bool)
        self._count = np.zeros((n, n), np.uint8)
        self._last = np.zeros((n, n), np.float32)
        self._flicker = np.zeros((n, n), np.float32)
        #: chroma: running mean and deviation of the two chromaticities, allocated on first use
        self._cmean: np.ndarray | None = None
        self._cdev: np.ndarray | None = None
        self._shape: tuple[int, int] | None = None
        self._last_o: np.ndarray | None = None
        self._residual = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        self.n_registered_ = 0
        self.n_runaway_ = 0
        #: lighting: coefficients of log L over the basis terms, and each pixel's mean basis
        self.lighting_coef_ = np.zeros(_N_TERMS)
        self._phibar = np.zeros((_N_TERMS, n, n), np.float32) if self.lighting else None
        self._phi: np.ndarray | None = None
        return self

    def lighting_field(self) -> np.ndarray | None:
        """The current lighting estimate ``L`` over the reduced image, shape (h, w), float32
        (None before the first frame or with ``lighting=False``); its value at the image centre is 1."""
        if self._phi is None:
            return None
        k, h, w = self._phi.shape
        return np.exp(self.lighting_coef_.astype(np.float32) @ self._phi.reshape(k, h * w)).reshape(h, w)

    def _fit_lighting(self, aligned: np.ndarray, mean: np.ndarray, dphi: np.ndarray, inlier: np.ndarray) -> None:
        """Refit ``lighting_coef_`` from the log ratio of the frame to its places' means (inliers only).

        ``aligned`` and ``mean`` are normalised by the current estimate and ``dphi`` is
        ``phi(x) - phibar`` on every fourth pixel of every fourth row, so the raw log ratio is
        ``log(aligned / mean) + theta . dphi`` and equals ``theta_true . dphi`` plus the frame's
        exposure change (an intercept) and noise."""
        sel = inlier[::4, ::4]  # every 16th pixel: plenty for seven unknowns
        if sel.sum() < 100:
            return
        a = dphi[:, sel].astype(np.float64)  # (K, N)
        theta = self.lighting_coef_
        d = np.log(aligned[::4, ::4][sel] / mean[::4, ::4][sel]).astype(np.float64) + theta @ a
        a = np.vstack([a, np.ones(d.size)])  # the intercept: a change of the whole frame's exposure
        n = d.size
        m = a @ a.T / n
        b = a @ d / n
        # ridge towards the current estimate: what this frame's motion does not reveal is kept
        k = len(theta)
        ridge = np.zeros(k + 1)
        ridge[:k] = self.lighting_ridge
        prior = np.append(theta, 0.0)
        fit = np.linalg.solve(m + np.diag(ridge), b + ridge * prior)[:k]
        self.lighting_coef_ = np.clip(theta + self.lighting_step * (fit - theta), -3.0, 3.0)

    def _window(self, top: int, left: int, h: int, w: int):
        """Index of the canvas window (views when it does not wrap)."""
        n = self.canvas_px
        top, left = top % n, left % n
        if top + h <= n and left + w <= n:
            return np.s_[top:top + h, left:left + w]
        return np.ix_((np.arange(h) + top) % n, (np.arange(w) + left) % n)

    def _small_peaks(self, excess: np.ndarray, seen: np.ndarray, s: int, shape: tuple[int, int]) -> np.ndarray:
        """Per cell, the largest mean excess over a ``small_px`` square (at least 3/4 seen) inside it."""
        import cv2

        b = max(1, int(round(self.small_px / self.downscale)))
        num = cv2.blur(np.where(seen, excess, 0).astype(np.float32), (b, b), borderType=cv2.BORDER_CONSTANT)
        den = cv2.blur(seen.astype(np.float32), (b, b), borderType=cv2.BORDER_CONSTANT)
        loc = np.where(den > 0.75, num / np.maximum(den, 1e-6), 0.0).astype(np.float32)
        rows, cols = shape
        h, w = loc.shape
        pad = np.zeros((rows * s, cols * s), np.float32)
        hh, ww = min(h, rows * s), min(w, cols * s)
        pad[:hh, :ww] = loc[:hh, :ww]
        return pad.reshape(rows, s, cols, s).max(axis=(1, 3))

    @staticmethod
    def _put(canvas: np.ndarray, win, values: np.ndarray, where: np.ndarray) -> None:
        """``canvas[win] = values`` where ``where`` (in place when the window is a view)."""
        if isinstance(win[0], slice):
            np.copyto(canvas[win], values, where=where, casting="unsafe")
        else:
            canvas[win] = np.where(where, values, canvas[win]).astype(canvas.dtype, copy=False)

    @staticmethod
    def _planes(canvas: np.ndarray, win) -> np.ndarray:
        """The window of a canvas of planes (K, n, n), shape (K, h, w): a view, or a copy when it wraps."""
        return canvas[:, win[0], win[1]]

    @staticmethod
    def _store_planes(canvas: np.ndarray, win, values: np.ndarray) -> None:
        """Write back what :meth:`_planes` gave for a wrapped window (a view was written in place)."""
        if not isinstance(win[0], slice):
            canvas[:, win[0], win[1]] = values

    def _chroma_excess(self, chroma: np.ndarray, win, warp: np.ndarray, sub: np.ndarray, young: np.ndarray,
                       excess: np.ndarray):
        """Raise ``excess`` (h, w) to the chroma planes' excess; what :meth:`_chroma_learn` needs."""
        import cv2

        if self._cmean is None:
            self._cmean = np.zeros((2, self.canvas_px, self.canvas_px), np.float32)
            self._cdev = np.zeros((2, self.canvas_px, self.canvas_px), np.float32)
        h, w = chroma.shape[1:]
        flags = cv2.INTER_LINEAR + cv2.WARP_INVERSE_MAP
        cal = np.stack([cv2.warpAffine(chroma[p], warp, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT)
                        for p in range(2)])
        # views of the canvas when the window does not wrap (the kernels then learn in place)
        cmean, cdev = self._planes(self._cmean, win), self._planes(self._cdev, win)
        meds = np.array([median(cdev[p][::2, ::2][sub]) if sub.any() else self.floor_chroma for p in range(2)],
                        np.float32)
        floors = np.maximum(np.float32(self.floor_chroma), np.float32(0.5) * meds)
        _chroma.excess_into(cal, cmean, cdev, floors, young, excess)
        return cal, cmean, cdev, floors, young, meds

    def _chroma_learn(self, state, win, rate: np.ndarray, seen: np.ndarray, covered: np.ndarray) -> None:
        """Learn the chroma planes' means and deviations as the grey one's (same rates, same clip)."""
        cal, cmean, cdev, floors, y, meds = state
        clip_k = float(self.outlier_k) if self.clip_deviation else 0.0
        _chroma.learn(cal, cmean, cdev, floors, y, rate, seen, covered, clip_k, meds)
        self._store_planes(self._cmean, win, cmean)
        self._store_planes(self._cdev, win, cdev)

    def _register(self, grey: np.ndarray, mean: np.ndarray, dev: np.ndarray, seen: np.ndarray, frac: np.ndarray,
                  last: np.ndarray, flip_grey: float, dev_med: float):
        """The frame resampled onto the window's pixels, its coverage and the warp used (affine residual by ECC)."""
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
            box = np.ones((5, 5), np.uint8)
            moved = cv2.dilate((np.abs(pre - last) > flip_grey).astype(np.uint8), box) > 0
            fit = seen & ~moved
            if self.fit_outlier_k is not None:
                # nor what is far from its place's background (what appeared and stays still)
                scale = np.maximum(dev, np.float32(max(self.floor_grey, 0.5 * dev_med)))
                strange = cv2.dilate((np.abs(pre - mean) > np.float32(self.fit_outlier_k) * scale).astype(np.uint8), box) > 0
                fit &= ~strange
                if fit.sum() < 0.7 * seen.sum():  # a fine texture resampled flags much of itself as moved
                    fit = seen & ~strange
                if fit.sum() < 0.6 * seen.sum():  # the warp itself changed: fit on all
                    fit = seen
            elif fit.sum() < 0.7 * seen.sum():  # the warp itself changed: fit on all
                fit = seen
            crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, self.ecc_iterations, 1e-4)
            try:
                # the warp maps window pixels to frame pixels: frame(W x) ~ mosaic(x)
                _, warp = cv2.findTransformECC(mean, grey, init.astype(np.float32), cv2.MOTION_AFFINE, crit,
                                               fit.astype(np.uint8), 3)
            except cv2.error:  # no convergence (a frame with no texture, a jump): the shift alone
                warp = None
        if warp is not None:
            # a residual that changed by more than a camera's motion does in one frame (its
            # linear part by max_warp, the view's centre by max_jump_px) is the fit running off on
            # a view with little texture: the shift alone, and start over
            wd = np.asarray(warp, np.float64)
            centre = np.array([0.5 * w, 0.5 * h, 1.0])
            jump = float(np.abs((wd - init) @ centre).max())
            if self.max_warp is not None and (np.abs(wd[:, :2] - init[:, :2]).max() > self.max_warp or jump > self.max_jump_px):
                warp = None
                self._residual = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
                self.n_runaway_ += 1
        if warp is None:
            warp = np.float32([[1, 0, -frac[0]], [0, 1, -frac[1]]])
        else:
            self._residual = warp.astype(np.float64)
            self._residual[:, 2] += frac
            self.n_registered_ += 1
        flags = cv2.INTER_LINEAR + cv2.WARP_INVERSE_MAP
        aligned = cv2.warpAffine(grey, warp, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT)
        covered = cv2.warpAffine(np.ones_like(grey), warp, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT) > 0.999
        return aligned, covered, warp

    def update(self, grey: np.ndarray, origin_px: np.ndarray | tuple[float, float] | None,
               shape: tuple[int, int] | None = None, chroma: np.ndarray | None = None) -> np.ndarray:
        """Score a frame against its places' background, then learn it.

        Parameters
        ----------
        grey : ndarray, shape (h, w), float32
            The frame's grey image reduced by ``downscale``.
        origin_px : array-like, shape (2,), or None
            The frame's origin in the common frame, full-resolution pixels (None: 0, a fixed camera).
        shape : (int, int), optional
            (rows, cols) of the cell grid (default: from the reduced image's size).
        chroma : ndarray, shape (2, h, w), float32, optional
            The frame's :func:`chroma_planes` (used with ``chroma=True``; None: grey alone).

        Returns
        -------
        ndarray, shape (rows, cols), float64
            Per cell, the mean over its pixels with a background of ``|frame - mean| / deviation``
            (or the largest such mean over a ``small_px`` square inside it, when larger); NaN
            where less than half the cell has been seen before.
        """
        grey = np.asarray(grey, dtype=np.float32)
        if grey.ndim != 2:
            raise ValueError(f"grey must be a 2-D image, got shape {grey.shape}")
        if self._shape is not None and self._shape != grey.shape:
            self.reset()
        self._shape = grey.shape
        h, w = grey.shape
        if not self.chroma:
            chroma = None
        if chroma is not None:
            chroma = np.asarray(chroma, dtype=np.float32)
            if chroma.shape != (2, h, w):
                raise ValueError(f"chroma must have shape {(2, h, w)} (two planes of the grey image's), got {chroma.shape}")
        field = None
        if self.lighting:
            if self._phi is None or self._phi.shape[1:] != grey.shape:
                self._phi = _lighting_basis(h, w)
            field = self.lighting_field()
            grey = grey / field
        f = self.downscale
        o = np.zeros(2) if origin_px is None else np.asarray(origin_px, dtype=np.float64).reshape(2) / f
        o_int = np.floor(o)
        frac = o - o_int
        # the first frame lands in the middle of the canvas, far from its wrap-around
        half = self.canvas_px // 2
        win = self._window(int(o_int[1]) + half, int(o_int[0]) + half, h, w)
        mean_raw, dev, seen0, last = self._mean[win], self._dev[win], self._seen[win], self._last[win]
        if field is not None:
            # the mosaic holds raw grey levels; its places, lit as they were on average, are seen
            # through the current estimate: mean_raw / L(phibar)
            phibar = self._planes(self._phibar, win)
            k = phibar.shape[0]
            mean = mean_raw * np.exp(-(self.lighting_coef_.astype(np.float32) @ phibar.reshape(k, h * w))).reshape(h, w)
        else:
            mean = mean_raw
        sub = seen0[::2, ::2]  # the median of every fourth pixel: the frame's usual deviation, at a quarter of the cost
        dev_med = median(dev[::2, ::2][sub]) if sub.any() else 4.0
        # a pixel *flips* when it changes by more than this since it was last seen (against the
        # frame's usual deviation, not the pixel's, which a pixel that swings or flickers inflates)
        flip_grey = self.outlier_k * max(self.floor_grey, dev_med)
        aligned, covered, warp = self._register(grey, mean, dev, seen0, frac, last, flip_grey, dev_med)
        seen = seen0 & covered
        f32 = np.float32
        # the sensor's noise is in raw grey levels: a dark corner's, normalised, is larger
        floor_px = np.full((h, w), f32(self.floor_grey)) if field is None else f32(self.floor_grey) / field
        count = self._count[win]
        diff, scale, young, excess = (np.empty((h, w), np.float32) for _ in range(4))
        # the mean of a few views is itself uncertain: the scale grows by young_views / views
        _mosaic.grey_excess(aligned, mean, dev, floor_px, f32(0.5 * dev_med), count, f32(self.young_views),
                            bool(self.young_views), diff, scale, young, excess)
        if chroma is not None:
            cstate = self._chroma_excess(chroma, win, warp, sub, young, excess)
        # a pixel that flips often between frames (a thing swinging or flickering at the place, a
        # fan, a plant in the current) is no evidence of anything new, however far from its mean
        if self.flip_tolerance_px:
            import cv2

            # outside the last view's range within t pixels (interpolated), t the frame's
            # displacement since the last one up to the tolerance: the edges of a thin,
            # contrasted thing (a knife, a cable) resampled at another sub-pixel phase do not
            # flip, while a fixed camera's frames are sampled alike and a thing moving slowly in
            # its view still flips
            moved = float(np.hypot(*(o - self._last_o))) if self._last_o is not None else 0.0
            t = f32(min(self.flip_tolerance_px, moved))
            k = np.ones((3, 3), np.uint8)
            low, high = cv2.erode(last, k), cv2.dilate(last, k)
        else:
            t, low, high = f32(0.0), last, last
        flicker = self._flicker[win]
        rate = np.empty((h, w), np.float32)
        # flips, the flicker's running mean, flickering pixels' excess zeroed, each pixel's learning rate
        _mosaic.flicker_rates(aligned, last, low, high, bool(self.flip_tolerance_px), t, seen, covered,
                              flicker, excess, f32(flip_grey), f32(self.rate), f32(self.flicker_max),
                              f32(self.outlier_k), f32(self.outlier_rate), rate)
        s = max(1, self.cell_size_px // self.downscale)
        if shape is None:
            shape = (-(-h * self.downscale // self.cell_size_px), -(-w * self.downscale // self.cell_size_px))
        score = cell_means(excess, seen, s, shape, min_fraction=0.5)
        if self.small_px:
            score = np.where(np.isfinite(score), np.maximum(score, self._small_peaks(excess, seen, s, shape)), score)
        aligned_raw = aligned
        if field is not None:
            aligned_raw = aligned * field
            inlier = seen & (excess < self.outlier_k) & (flicker <= self.flicker_max) & (mean > 8.0) & (aligned > 8.0)
            self._fit_lighting(aligned, mean, self._phi[:, ::4, ::4] - phibar[:, ::4, ::4], inlier)
            # phibar moves towards phi at the mean's own rate; where first seen it is phi; where not
            # covered it stays
            w8 = np.where(seen, rate, np.float32(1.0)) * covered
            phibar += w8 * (self._phi - phibar)
            self._store_planes(self._phibar, win, phibar)
        # an outlier's difference, clipped, teaches the deviation: else what appeared widens its own
        # pixels' range by a tenth of its contrast in twenty frames and stops looking new
        new_mean, new_dev = np.empty((h, w), np.float32), np.empty((h, w), np.float32)
        _mosaic.learn_grey(aligned_raw, mean_raw, dev, diff, scale, rate, seen,
                           f32(self.outlier_k) if self.clip_deviation else f32(0.0), f32(dev_med), new_mean, new_dev)
        if chroma is not None:
            self._chroma_learn(cstate, win, rate, seen, covered)
        self._put(self._mean, win, new_mean, covered)
        self._put(self._dev, win, new_dev, covered)
        self._seen[win] = seen0 | covered
        self._put(self._count, win, np.minimum(count, 254) + 1, covered)
        self._put(self._last, win, aligned, covered)
        self._flicker[win] = flicker
        self._last_o = o
        return score
