"""Input images for the word extractors: format checks, conversion and optional preprocessing (L1).

Extractors accept H x W x 3 uint8 BGR (the project convention), H x W grayscale, H x W x 1 and
H x W x 4 BGRA uint8 images; anything else is rejected with an error that names the input and
says how to fix it. OpenCV is imported lazily inside the functions that need it.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from .._validation import check_int, check_positive

__all__ = ["as_bgr", "as_gray", "Preprocessor"]

logger = logging.getLogger(__name__)

_HOW = "pass an H x W x 3 uint8 BGR image (grayscale H x W and BGRA H x W x 4 uint8 are converted)"


def _check_image(name: str, image: Any) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise TypeError(f"{name} must be a numpy array, got {type(image).__name__}; {_HOW}")
    if image.dtype != np.uint8:
        hint = (
            "convert with (np.clip(image, 0, 1) * 255).astype(np.uint8)"
            if image.dtype.kind == "f"
            else "scale it to 0..255 and convert with image.astype(np.uint8)"
        )
        raise TypeError(f"{name} must have dtype uint8, got {image.dtype}; {hint}")
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (1, 3, 4)):
        raise ValueError(f"{name} must be H x W, H x W x 1, H x W x 3 or H x W x 4, got shape {image.shape}; {_HOW}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"{name} is empty (shape {image.shape}); pass an image with at least one pixel")
    return image


def as_bgr(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Return ``image`` as a C-contiguous H x W x 3 uint8 BGR array.

    Parameters
    ----------
    image : ndarray, shape (H, W), (H, W, 1), (H, W, 3) or (H, W, 4), uint8
        Grayscale, BGR or BGRA (alpha is dropped).
    name : str
        Name used in error messages.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        The input itself when it already is contiguous BGR, else a converted copy.
    """
    img = _check_image(name, image)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    elif img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    elif img.shape[2] == 4:
        img = img[:, :, :3]
    return np.ascontiguousarray(img)


def as_gray(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Return ``image`` as a C-contiguous H x W uint8 grayscale array (BGR weights as OpenCV)."""
    img = _check_image(name, image)
    if img.ndim == 2:
        return np.ascontiguousarray(img)
    if img.shape[2] == 1:
        return np.ascontiguousarray(img[:, :, 0])
    import cv2

    return cv2.cvtColor(np.ascontiguousarray(img[:, :, :3]), cv2.COLOR_BGR2GRAY)


class Preprocessor:
    """Optional frame preprocessing before word extraction.

    Parameters
    ----------
    max_width_px : int, optional
        Frames wider than this are downscaled (area interpolation, aspect kept) before words
        are extracted. ``None`` keeps the full resolution.
    clahe : bool
        Apply CLAHE (contrast-limited adaptive histogram equalisation) to the L channel of
        the Lab image, as used for underwater footage.
    clahe_clip_limit : float
        CLAHE clip limit.
    clahe_tile_grid : int
        CLAHE tiles per image side.

    Notes
    -----
    :meth:`apply` returns the processed image and the factors that map its pixel coordinates
    back to the input frame, so that words can be reported in input-frame coordinates.
    """

    def __init__(
        self,
        max_width_px: int | None = None,
        *,
        clahe: bool = False,
        clahe_clip_limit: float = 2.0,
        clahe_tile_grid: int = 8,
    ) -> None:
        if max_width_px is not None:
            check_int("max_width_px", max_width_px, minimum=1)
        check_positive("clahe_clip_limit", clahe_clip_limit)
        check_int("clahe_tile_grid", clahe_tile_grid, minimum=1)
        self.max_width_px = max_width_px
        self.clahe = bool(clahe)
        self.clahe_clip_limit = float(clahe_clip_limit)
        self.clahe_tile_grid = int(clahe_tile_grid)
        self._clahe_op: Any = None

    def __repr__(self) -> str:
        return (
            f"Preprocessor(max_width_px={self.max_width_px}, clahe={self.clahe}, "
            f"clahe_clip_limit={self.clahe_clip_limit}, clahe_tile_grid={self.clahe_tile_grid})"
        )

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_clahe_op"] = None  # OpenCV objects do not pickle
        return state

    @property
    def is_identity(self) -> bool:
        """True when :meth:`apply` returns its input unchanged."""
        return self.max_width_px is None and not self.clahe

    def apply(self, image_bgr: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
        """Preprocess one frame.

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8

        Returns
        -------
        image : ndarray, shape (h, w, 3), uint8
            The processed frame (the input itself when nothing applies).
        scale_xy : tuple of float
            ``(W / w, H / h)``: multiply processed-image coordinates by these to get input-frame
            coordinates.
        """
        img = as_bgr(image_bgr, "image_bgr")
        h0, w0 = img.shape[:2]
        if self.is_identity:
            return img, (1.0, 1.0)
        import cv2

        if self.max_width_px is not None and w0 > self.max_width_px:
            w = self.max_width_px
            h = max(1, int(round(h0 * w / w0)))
            img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        if self.clahe:
            if self._clahe_op is None:
                grid = (self.clahe_tile_grid, self.clahe_tile_grid)
                self._clahe_op = cv2.createCLAHE(clipLimit=self.clahe_clip_limit, tileGridSize=grid)
            lab = cv2.cvtColor(img, cv2.COLOR_BGR2LAB)
            lab[:, :, 0] = self._clahe_op.apply(np.ascontiguousarray(lab[:, :, 0]))
            img = cv2.cvtColor(lab, cv2.COLOR_LAB2BGR)
        h, w = img.shape[:2]
        return img, (w0 / w, h0 / h)
