"""Argument validation helpers shared by the whole package (L0, numpy only).

Every error names the parameter, states what was expected and what was given,
so that a user can fix the call without reading the source.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "as_array",
    "check_finite",
    "check_in",
    "check_int",
    "check_nonneg",
    "check_positive",
    "check_probability",
    "check_image_bgr",
]


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape} and dtype {value.dtype}"
    return f"{value!r} ({type(value).__name__})"


def check_int(name: str, value: Any, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """Return ``value`` as ``int`` after checking it is an integer within bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {_describe(value)}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {v}")
    if maximum is not None and v > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {v}")
    return v


def check_real(name: str, value: Any) -> float:
    """Return ``value`` as float after checking it is a finite real number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {_describe(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def check_positive(name: str, value: Any) -> float:
    """Return ``value`` as float after checking it is finite and > 0."""
    v = check_real(name, value)
    if v <= 0:
        raise ValueError(f"{name} must be > 0, got {v}")
    return v


def check_nonneg(name: str, value: Any) -> float:
    """Return ``value`` as float after checking it is finite and >= 0."""
    v = check_real(name, value)
    if v < 0:
        raise ValueError(f"{name} must be >= 0, got {v}")
    return v


def check_probability(name: str, value: Any) -> float:
    """Return ``value`` as float after checking 0 <= value <= 1."""
    v = check_real(name, value)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {v}")
    return v


def check_in(name: str, value: Any, allowed: tuple[Any, ...] | list[Any]) -> Any:
    """Check ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")
    return value


def as_array(
    name: str,
    value: Any,
    *,
    dtype: Any,
    ndim: int | None = None,
    shape: tuple[int | None, ...] | None = None,
    casting: str = "same_kind",
) -> np.ndarray:
    """Convert ``value`` to a C-contiguous array of ``dtype`` and check its shape.

    Parameters
    ----------
    name : str
        Name used in error messages.
    value : array_like
        Input.
    dtype : numpy dtype
        Target dtype. Integer targets reject non-integral floats.
    ndim : int, optional
        Required number of dimensions.
    shape : tuple of int or None, optional
        Required shape; ``None`` entries match any length.
    """
    arr = np.asarray(value)
    target = np.dtype(dtype)
    if arr.dtype == object:
        raise TypeError(f"{name} must be a numeric array, got an object array")
    if target.kind in "iu" and arr.dtype.kind == "f":
        if arr.size and not np.all(np.isfinite(arr) & (arr == np.round(arr))):
            raise TypeError(f"{name} must hold integers, got non-integral floats ({arr.dtype})")
    elif target.kind in "iu" and arr.dtype.kind not in "iub" and arr.size:
        raise TypeError(f"{name} must be an integer array, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=target)
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    return arr


def check_finite(name: str, arr: np.ndarray) -> np.ndarray:
    """Raise if ``arr`` holds NaN or inf."""
    if arr.size and not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise ValueError(f"{name} must be finite, got {bad} NaN/inf value(s)")
    return arr


def check_image_bgr(name: str, image: Any) -> np.ndarray:
    """Check ``image`` is an H x W x 3 uint8 BGR array and return it.

    Grayscale (H x W) and BGRA (H x W x 4) inputs are *not* converted here: callers that
    accept them convert first (adapters own colour conversion).
    """
    if not isinstance(image, np.ndarray):
        raise TypeError(f"{name} must be a numpy array (H x W x 3 uint8 BGR), got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise TypeError(
            f"{name} must have dtype uint8, got {image.dtype}; scale to 0..255 and use "
            "image.astype(np.uint8)"
        )
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"{name} must be H x W x 3 (BGR), got shape {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"{name} is empty (shape {image.shape})")
    return image
