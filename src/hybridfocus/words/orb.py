"""ORB words: OpenCV ORB descriptors quantised to the nearest vocabulary word (L1).

OpenCV is imported lazily, inside the methods that run ORB, so importing this module stays
numpy + numba only (see ``docs/architecture.md``).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from .._validation import check_in, check_int, check_positive
from ..types import WordObservations
from .base import clip_xy_px, empty_observations
from .preprocess import as_gray
from .vocabulary import Vocabulary, as_vocabulary

__all__ = ["OrbDetector", "OrbWordExtractor", "ORB_DESCRIPTOR_BYTES"]

#: Bytes per ORB descriptor (256 bits).
ORB_DESCRIPTOR_BYTES = 32
_SCORES = ("harris", "fast")


class OrbDetector:
    """OpenCV ORB keypoints and descriptors with validated parameters.

    Parameters
    ----------
    n_keypoints : int
        Maximum number of keypoints per frame (OpenCV ``nfeatures``).
    n_levels : int
        Pyramid levels.
    scale_factor : float
        Pyramid decimation ratio, > 1.
    edge_threshold_px : int
        Border where no keypoints are detected.
    fast_threshold : int
        FAST corner threshold (0..255).
    patch_size_px : int
        Size of the patch the descriptor samples.
    score : {"harris", "fast"}
        Keypoint ranking; ``"fast"`` is slightly faster and may return a few more keypoints
        than ``n_keypoints``.
    """

    def __init__(
        self,
        n_keypoints: int = 1000,
        *,
        n_levels: int = 8,
        scale_factor: float = 1.2,
        edge_threshold_px: int = 31,
        fast_threshold: int = 20,
        patch_size_px: int = 31,
        score: str = "harris",
    ) -> None:
        self.n_keypoints = check_int("n_keypoints", n_keypoints, minimum=1)
        self.n_levels = check_int("n_levels", n_levels, minimum=1)
        self.scale_factor = check_positive("scale_factor", scale_factor)
        if self.scale_factor <= 1.0:
            raise ValueError(f"scale_factor must be > 1, got {self.scale_factor}")
        self.edge_threshold_px = check_int("edge_threshold_px", edge_threshold_px, minimum=0)
        self.fast_threshold = check_int("fast_threshold", fast_threshold, minimum=0, maximum=255)
        self.patch_size_px = check_int("patch_size_px", patch_size_px, minimum=2)
        self.score = check_in("score", score, _SCORES)
        self._orb: Any = None

    def get_params(self) -> dict[str, Any]:
        """Constructor parameters (recorded in trained vocabularies)."""
        return {
            "n_keypoints": self.n_keypoints,
            "n_levels": self.n_levels,
            "scale_factor": self.scale_factor,
            "edge_threshold_px": self.edge_threshold_px,
            "fast_threshold": self.fast_threshold,
            "patch_size_px": self.patch_size_px,
            "score": self.score,
        }

    def __repr__(self) -> str:
        return "OrbDetector(" + ", ".join(f"{k}={v!r}" for k, v in self.get_params().items()) + ")"

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_orb"] = None  # cv2 objects do not pickle; rebuilt on first use
        return state

    def _make_orb(self) -> Any:
        import cv2

        score = cv2.ORB_HARRIS_SCORE if self.score == "harris" else cv2.ORB_FAST_SCORE
        return cv2.ORB_create(
            nfeatures=self.n_keypoints,
            scaleFactor=self.scale_factor,
            nlevels=self.n_levels,
            edgeThreshold=self.edge_threshold_px,
            firstLevel=0,
            WTA_K=2,
            scoreType=score,
            patchSize=self.patch_size_px,
            fastThreshold=self.fast_threshold,
        )

    def detect_and_describe(self, image: np.ndarray, name: str = "image") -> tuple[np.ndarray, np.ndarray]:
        """Keypoint positions and descriptors of one frame.

        Parameters
        ----------
        image : ndarray, shape (H, W) or (H, W, 3|4), uint8
            Grayscale, BGR or BGRA frame.
        name : str
            Name used in error messages.

        Returns
        -------
        xy_px : ndarray, shape (n, 2), float32
            Keypoint positions (x, y) in pixels of ``image``, inside ``[0, W) x [0, H)``.
        descriptors : ndarray, shape (n, 32), uint8
            ORB descriptors; n = 0 for frames that are blank or too small
            (either side <= 2 * edge_threshold_px).
        """
        gray = as_gray(image, name)
        h, w = gray.shape
        empty = (np.zeros((0, 2), np.float32), np.zeros((0, ORB_DESCRIPTOR_BYTES), np.uint8))
        border = max(2 * self.edge_threshold_px, 2)
        if w <= border or h <= border:
            return empty
        if self._orb is None:
            self._orb = self._make_orb()
        import cv2

        keypoints, descriptors = self._orb.detectAndCompute(gray, None)
        if descriptors is None or len(keypoints) == 0:
            return empty
        xy = np.ascontiguousarray(cv2.KeyPoint_convert(keypoints), dtype=np.float32).reshape(-1, 2)
        return clip_xy_px(xy, w, h), np.ascontiguousarray(descriptors, dtype=np.uint8)


class OrbWordExtractor:
    """ORB words: each keypoint's descriptor mapped to its nearest vocabulary word.

    Parameters
    ----------
    vocabulary : Vocabulary, path or None
        An ORB vocabulary, a path to a vocabulary file, or ``None`` for the packaged
        default (V = 5000, see ``docs/words.md``).
    n_keypoints, n_levels, scale_factor, edge_threshold_px, fast_threshold, patch_size_px, score
        ORB parameters, see :class:`OrbDetector`.

    Attributes
    ----------
    vocabulary : Vocabulary
    detector : OrbDetector
    vocabulary_size : int
        V; word ids lie in ``[0, V)``.
    word_types : tuple
        ``(("orb", V),)``.

    Examples
    --------
    >>> ex = OrbWordExtractor()                        # doctest: +SKIP
    >>> words = ex.extract(frame_bgr, stamp_ns=0)      # doctest: +SKIP
    """

    def __init__(
        self,
        vocabulary: Vocabulary | str | os.PathLike[str] | None = None,
        *,
        n_keypoints: int = 1000,
        n_levels: int = 8,
        scale_factor: float = 1.2,
        edge_threshold_px: int = 31,
        fast_threshold: int = 20,
        patch_size_px: int = 31,
        score: str = "harris",
    ) -> None:
        vocab = as_vocabulary(vocabulary)
        if vocab.descriptor_type != "orb" or vocab.descriptor_bytes != ORB_DESCRIPTOR_BYTES:
            raise ValueError(
                f"OrbWordExtractor needs an ORB vocabulary of {ORB_DESCRIPTOR_BYTES}-byte words, got a "
                f"{vocab.descriptor_type!r} vocabulary of {vocab.descriptor_bytes}-byte words"
            )
        self.vocabulary = vocab
        self.detector = OrbDetector(
            n_keypoints,
            n_levels=n_levels,
            scale_factor=scale_factor,
            edge_threshold_px=edge_threshold_px,
            fast_threshold=fast_threshold,
            patch_size_px=patch_size_px,
            score=score,
        )
        self.vocabulary_size = vocab.size
        self.word_types: tuple[tuple[str, int], ...] = (("orb", vocab.size),)

    def __repr__(self) -> str:
        return f"OrbWordExtractor(vocabulary={self.vocabulary!r}, detector={self.detector!r})"

    def extract(self, image_bgr: np.ndarray, stamp_ns: int) -> WordObservations:
        """ORB words of one frame.

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
            BGR frame; grayscale (H, W) and BGRA (H, W, 4) uint8 are accepted too.
        stamp_ns : int
            Frame timestamp, nanoseconds.

        Returns
        -------
        WordObservations
            One word per keypoint (ids in ``[0, V)``) at the keypoint position.
        """
        xy, descriptors = self.detector.detect_and_describe(image_bgr, "image_bgr")
        h, w = image_bgr.shape[:2]
        if xy.shape[0] == 0:
            return empty_observations(stamp_ns, self.vocabulary_size, (w, h))
        ids = self.vocabulary.quantizer.quantize(descriptors)
        return WordObservations(ids, xy, stamp_ns, self.vocabulary_size, (w, h))
