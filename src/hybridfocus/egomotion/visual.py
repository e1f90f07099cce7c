"""Ego-motion from the images: the global translation between consecutive frames by phase correlation (L1).

numpy FFT by default; OpenCV's ``cv2.phaseCorrelate`` optionally, imported when first used.
The stateful stage :class:`PhaseCorrelationMotion` follows the
:class:`~hybridfocus.egomotion.image_motion.EgoMotionSource` interface.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import check_in, check_int, check_nonneg, check_positive
from .image_motion import ImageMotion

__all__ = ["PhaseCorrelationMotion", "phase_correlate"]


def _gray_small(image: np.ndarray, downscale: int) -> np.ndarray:
    """Grey image (BT.601 weights on BGR) block-averaged by ``downscale``, float64."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4) and img.dtype == np.uint8:
        import cv2

        # OpenCV's conversion (the same weights, rounded to 8 bits) and an area resize (the block
        # mean for an integer factor): a quarter of the numpy expression's time at 640x480
        g8 = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
        d = downscale
        h, w = (g8.shape[0] // d) * d, (g8.shape[1] // d) * d
        if h == 0 or w == 0:
            raise ValueError(f"image of shape {img.shape} is smaller than downscale={d}")
        g32 = g8[:h, :w].astype(np.float32)
        return (cv2.resize(g32, (w // d, h // d), interpolation=cv2.INTER_AREA) if d > 1 else g32).astype(np.float64)
    if img.ndim == 3:
        if img.shape[2] not in (3, 4):
            raise ValueError(f"image must be H x W, H x W x 3 (BGR) or H x W x 4, got shape {img.shape}")
        g = img[..., 0] * 0.114 + img[..., 1] * 0.587 + img[..., 2] * 0.299
    elif img.ndim == 2:
        g = img.astype(np.float64)
    else:
        raise ValueError(f"image must be H x W or H x W x 3 (BGR), got shape {img.shape}")
    d = downscale
    if d > 1:
        h, w = (g.shape[0] // d) * d, (g.shape[1] // d) * d
        if h == 0 or w == 0:
            raise ValueError(f"image of shape {img.shape} is smaller than downscale={d}")
        g = g[:h, :w].reshape(h // d, d, w // d, d).mean(axis=(1, 3))
    return np.asarray(g, dtype=np.float64)


def _subpixel(r: np.ndarray, iy: int, ix: int) -> tuple[float, float]:
    """Peak position refined by a centroid over the 3 x 3 neighbourhood (cyclic)."""
    h, w = r.shape
    ys = (np.arange(iy - 1, iy + 2)) % h
    xs = (np.arange(ix - 1, ix + 2)) % w
    patch = np.clip(r[np.ix_(ys, xs)], 0.0, None)
    tot = patch.sum()
    if tot <= 0:
        return float(iy), float(ix)
    off = np.array([-1.0, 0.0, 1.0])
    return iy + float(patch.sum(axis=1) @ off / tot), ix + float(patch.sum(axis=0) @ off / tot)


def phase_correlate(earlier: np.ndarray, later: np.ndarray, window: np.ndarray | None = None) -> tuple[float, float, float]:
    """Translation of ``later`` relative to ``earlier`` by phase correlation (numpy FFT).

    Parameters
    ----------
    earlier, later : ndarray, shape (H, W), float
        Grey images of one size.
    window : ndarray, shape (H, W), optional
        Apodisation window (default: a Hann window).

    Returns
    -------
    dx, dy : float
        Shift in pixels: ``later(x) ~ earlier(x - (dx, dy))``.
    response : float
        Height of the normalised correlation peak (about 1 for a perfect match, near 0 for none).
    """
    a = np.asarray(earlier, dtype=np.float64)
    b = np.asarray(later, dtype=np.float64)
    if a.ndim != 2 or a.shape != b.shape:
        raise ValueError(f"phase_correlate needs two 2-D images of one shape, got {a.shape} and {b.shape}")
    if window is None:
        window = np.outer(np.hanning(a.shape[0]), np.hanning(a.shape[1]))
    fa = np.fft.rfft2((a - a.mean()) * window)
    fb = np.fft.rfft2((b - b.mean()) * window)
    return _correlate_spectra(fa, fb, a.shape)


def _correlate_spectra(fa: np.ndarray, fb: np.ndarray, shape: tuple[int, int]) -> tuple[float, float, float]:
    cross = fb * np.conj(fa)
    mag = np.abs(cross)
    cross /= np.maximum(mag, 1e-12 * max(float(mag.max()), 1e-300))
    r = np.fft.irfft2(cross, s=shape)
    iy, ix = np.unravel_index(int(np.argmax(r)), r.shape)
    py, px = _subpixel(r, int(iy), int(ix))
    h, w = shape
    if py > h / 2:
        py -= h
    if px > w / 2:
        px -= w
    return float(px), float(py), float(max(0.0, min(1.0, r[iy, ix])))


class PhaseCorrelationMotion:
    """Ego-motion estimated from the images: the global translation between consecutive frames.

    Parameters
    ----------
    downscale : int
        Block-average the grey image by this factor first (default 2: 320 x 240 at 640 x 480).
    backend : {"numpy", "cv2"}
        ``numpy`` (default) uses :func:`phase_correlate` with a cached spectrum of the previous
        frame and a 3 x 3 centroid peak; ``cv2`` uses ``cv2.phaseCorrelate`` (imported when first
        used). On textured 640 x 480 frames both take 3-5 ms at ``downscale=2``; numpy's estimate
        was the more accurate (0.07 px against 0.3 px worst error).
    min_response : float
        Correlation peaks below this give ``ImageMotion.identity()`` (``source="none"``): the
        frames do not overlap enough to tell.
    max_shift_frac : float
        Estimates larger than this fraction of the image size are treated as failures too.

    Notes
    -----
    A translation model: rotation and scale changes between frames (small ones are tolerated)
    and large independently moving objects bias the estimate.
    """

    def __init__(self, downscale: int = 2, backend: str = "numpy", min_response: float = 0.03, max_shift_frac: float = 0.25) -> None:
        self.downscale = check_int("downscale", downscale, minimum=1)
        self.backend = check_in("backend", backend, ("numpy", "cv2"))
        self.min_response = check_nonneg("min_response", min_response)
        self.max_shift_frac = check_positive("max_shift_frac", max_shift_frac)
        self.reset()

    def reset(self) -> "PhaseCorrelationMotion":
        self._prev: np.ndarray | None = None
        self._prev_fft: np.ndarray | None = None
        self._window: np.ndarray | None = None
        self._use_cv2: bool | None = None
        self.last_response_ = math.nan
        return self

    def _cv2_available(self) -> bool:
        if self._use_cv2 is None:
            if self.backend == "cv2":
                try:
                    import cv2  # noqa: F401
                except ImportError:
                    raise ImportError("backend='cv2' needs OpenCV: pip install opencv-python-headless") from None
            self._use_cv2 = self.backend == "cv2"
        return self._use_cv2

    def estimate(self, earlier: np.ndarray, later: np.ndarray) -> ImageMotion:
        """Motion from image ``earlier`` to image ``later`` (H x W x 3 BGR or H x W grey), stateless."""
        a = _gray_small(earlier, self.downscale)
        b = _gray_small(later, self.downscale)
        if a.shape != b.shape:
            raise ValueError(f"images must have one size, got {np.shape(earlier)} and {np.shape(later)}")
        return self._result(*self._correlate(a, b, None), a.shape)

    def update(self, stamp_ns: int, image_bgr: np.ndarray | None = None) -> ImageMotion:
        """Motion from the previous image to ``image_bgr`` (identity on the first call).

        Parameters
        ----------
        stamp_ns : int
            Frame stamp (unused; kept for the ego-motion interface).
        image_bgr : ndarray, shape (H, W, 3), uint8
            The frame; every frame must have the first frame's size.
        """
        if image_bgr is None:
            raise ValueError("PhaseCorrelationMotion estimates motion from the images: pass image_bgr")
        g = _gray_small(image_bgr, self.downscale)
        prev = self._prev
        if prev is not None and prev.shape != g.shape:
            raise ValueError(f"frame size changed: {np.shape(image_bgr)} after a frame of another size; call reset() first")
        if prev is None:
            self._prev = g
            self._prev_fft = None
            return ImageMotion.identity()
        dx, dy, resp = self._correlate(prev, g, "cache")
        self._prev = g
        return self._result(dx, dy, resp, g.shape)

    def _correlate(self, a: np.ndarray, b: np.ndarray, cache: str | None) -> tuple[float, float, float]:
        if self._cv2_available():
            import cv2

            if self._window is None or self._window.shape != a.shape:
                self._window = cv2.createHanningWindow((a.shape[1], a.shape[0]), cv2.CV_64F)
            (dx, dy), resp = cv2.phaseCorrelate(a, b, self._window)
            return float(dx), float(dy), float(max(0.0, min(1.0, resp)))
        if self._window is None or self._window.shape != a.shape:
            self._window = np.outer(np.hanning(a.shape[0]), np.hanning(a.shape[1]))
            self._prev_fft = None
        w = self._window
        fa = self._prev_fft if (cache and self._prev_fft is not None) else np.fft.rfft2((a - a.mean()) * w)
        fb = np.fft.rfft2((b - b.mean()) * w)
        if cache:
            self._prev_fft = fb
        return _correlate_spectra(fa, fb, a.shape)

    def _result(self, dx: float, dy: float, resp: float, shape: tuple[int, ...]) -> ImageMotion:
        self.last_response_ = resp
        d = self.downscale
        h, w = shape[:2]
        too_far = abs(dx) > self.max_shift_frac * w or abs(dy) > self.max_shift_frac * h
        if resp < self.min_response or too_far or not (math.isfinite(dx) and math.isfinite(dy)):
            return ImageMotion.identity()
        return ImageMotion.translation(dx * d, dy * d, source="visual", confidence=resp)

    def __repr__(self) -> str:
        return f"PhaseCorrelationMotion(downscale={self.downscale}, backend={self.backend!r})"
