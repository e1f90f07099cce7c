"""Explicit random-number state for numba kernels (L0, numpy only).

Kernels take a ``uint64`` array of length 1 holding a xorshift64* state and advance
it in place, so that a fixed seed gives bit-identical serial runs and the state can
be saved with a model.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["check_random_state", "make_xorshift_state"]


def check_random_state(random_state: Any) -> np.random.Generator:
    """Turn ``None``, an int or a ``Generator`` into a ``numpy.random.Generator``."""
    if random_state is None or isinstance(random_state, (int, np.integer)):
        if isinstance(random_state, (int, np.integer)) and random_state < 0:
            raise ValueError(f"random_state must be a non-negative int, got {random_state}")
        return np.random.default_rng(random_state)
    if isinstance(random_state, np.random.Generator):
        return random_state
    raise TypeError(
        "random_state must be None, a non-negative int or a numpy.random.Generator, "
        f"got {type(random_state).__name__}"
    )


def make_xorshift_state(rng: np.random.Generator) -> np.ndarray:
    """Draw a non-zero xorshift64* state, shape (1,), dtype uint64."""
    state = rng.integers(1, np.iinfo(np.uint64).max, size=1, dtype=np.uint64, endpoint=True)
    return state
