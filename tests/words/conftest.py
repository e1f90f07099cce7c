"""Fixtures for the visual-word tests: real photos bundled with scikit-image, as BGR."""

from __future__ import annotations

import numpy as np
import pytest


def _bgr(name: str) -> np.ndarray:
    import skimage.data as skimage_data
    return np.ascontiguousarray(getattr(skimage_data, name)()[:, :, ::-1])


@pytest.fixture(scope="session")
def frame_640() -> np.ndarray:
    """A textured 640 x 480 BGR frame (scikit-image astronaut, resized)."""
    import cv2
    return cv2.resize(_bgr("astronaut"), (640, 480), interpolation=cv2.INTER_AREA)


@pytest.fixture(scope="session")
def coffee_bgr() -> np.ndarray:
    """scikit-image coffee photo, 600 x 400 BGR."""
    return _bgr("coffee")


@pytest.fixture(scope="session")
def orb_descriptors(frame_640) -> np.ndarray:
    """ORB descriptors of ``frame_640``, shape (n, 32), uint8."""
    from hybridfocus.words import OrbDetector

    _, desc = OrbDetector(1000).detect_and_describe(frame_640)
    return desc
