"""The detector protocol and the post-processing every backend shares.

A detector maps one H x W x 3 uint8 BGR image to :class:`~hybridfocus.types.Detections`
(boxes in that image's pixels). Backends decode their raw outputs into candidate boxes and
class scores and hand them to :meth:`DetectorBase._postprocess`, which applies, in order:
best class per candidate, score threshold, class filter, clipping to the image, per-class
greedy NMS and the detection cap.
"""

from __future__ import annotations

import logging
from typing import Iterable, Protocol, Sequence, runtime_checkable

import numpy as np

from .._validation import check_image_bgr, check_int, check_probability
from ..focus.top_down import match_class_ids
from ..types import Detections
from .coco import COCO_ALIASES
from .nms import batched_nms, nms

__all__ = ["Detector", "DetectorBase", "as_bgr_image"]

logger = logging.getLogger(__name__)

#: Candidates kept (by score) before NMS, bounding its cost on cluttered images.
MAX_NMS_CANDIDATES = 3000
#: the detectors' default confidence threshold (every backend, the CLI, the hybrid focus)
DEFAULT_CONF = 0.35


@runtime_checkable
class Detector(Protocol):
    """Anything with ``class_names`` and ``detect(image_bgr) -> Detections``."""

    @property
    def class_names(self) -> tuple[str, ...]: ...

    def detect(self, image_bgr: np.ndarray) -> Detections:
        """Detect objects in an H x W x 3 uint8 BGR image; boxes in its pixels."""
        ...


def as_bgr_image(image: np.ndarray, name: str = "image_bgr") -> np.ndarray:
    """Return an H x W x 3 uint8 BGR view/copy of ``image``.

    Grayscale (H x W or H x W x 1) is replicated to three channels and BGRA drops alpha;
    anything else must already be H x W x 3 uint8.

    Raises
    ------
    TypeError
        If ``image`` is not a uint8 numpy array.
    ValueError
        If its shape is not an image shape or it is empty.
    """
    if isinstance(image, np.ndarray) and image.dtype == np.uint8:
        if image.ndim == 2:
            image = np.repeat(image[:, :, None], 3, axis=2)
        elif image.ndim == 3 and image.shape[2] == 1:
            image = np.repeat(image, 3, axis=2)
        elif image.ndim == 3 and image.shape[2] == 4:
            image = image[:, :, :3]
    return check_image_bgr(name, image)


class DetectorBase:
    """Shared parameters and post-processing of the detector backends.

    Parameters
    ----------
    conf_threshold : float
        Minimum score in [0, 1] of a detection (``>=`` keeps).
    iou_threshold : float
        NMS IoU in [0, 1]: a box overlapping a better box of its class by more is dropped.
    classes : str, int, iterable of str or int, or None
        Class filter by name (``"bottle,cup"``) or id; None keeps all classes. Names are
        matched case-insensitively and COCO aliases (``tvmonitor``) are understood. A
        candidate is labelled with its best class first, then filtered, so filtered
        results are always a subset of unfiltered ones.
    max_detections : int
        Keep at most this many detections per image (best first).
    agnostic_nms : bool
        Suppress across classes instead of within each class.
    """

    #: other spellings of class names, understood wherever classes are named (COCO's old names)
    class_aliases = COCO_ALIASES

    def __init__(
        self,
        *,
        conf_threshold: float = DEFAULT_CONF,
        iou_threshold: float = 0.5,
        classes: str | int | Iterable[str | int] | None = None,
        max_detections: int = 100,
        agnostic_nms: bool = False,
    ) -> None:
        self.conf_threshold = check_probability("conf_threshold", conf_threshold)
        self.iou_threshold = check_probability("iou_threshold", iou_threshold)
        self.max_detections = check_int("max_detections", max_detections, minimum=1)
        self.agnostic_nms = bool(agnostic_nms)
        self.classes = classes
        self._class_names: tuple[str, ...] = ()
        self._class_filter: np.ndarray | None = None

    # -- class names and filter ------------------------------------------------------
    @property
    def class_names(self) -> tuple[str, ...]:
        """Names of all classes the model knows, indexed by class id."""
        return self._class_names

    @property
    def class_filter(self) -> np.ndarray | None:
        """Class ids kept by the filter, int32 (k,), or None for all."""
        return self._class_filter

    def _set_class_names(self, names: Sequence[str]) -> None:
        self._class_names = tuple(str(n) for n in names)
        self._class_filter = match_class_ids(self._class_names, self.classes, aliases=COCO_ALIASES)

    # -- inference ---------------------------------------------------------------------
    def detect(self, image_bgr: np.ndarray) -> Detections:
        """Detect objects in one image.

        Parameters
        ----------
        image_bgr : ndarray, shape (H, W, 3), uint8
            BGR image (grayscale H x W and BGRA H x W x 4 are converted).

        Returns
        -------
        Detections
            Boxes in the image's pixels (float32 (n, 4)), confidences (float32 (n,)), class
            ids (int32 (n,)) and the model's class names; sorted by decreasing confidence.
        """
        return self._detect(as_bgr_image(image_bgr))

    def __call__(self, image_bgr: np.ndarray) -> Detections:
        return self.detect(image_bgr)

    def _detect(self, image_bgr: np.ndarray) -> Detections:  # pragma: no cover - abstract
        raise NotImplementedError

    def _postprocess(
        self,
        boxes_xyxy: np.ndarray,
        scores: np.ndarray,
        image_wh: tuple[int, int],
        class_ids: np.ndarray | None = None,
    ) -> Detections:
        """Turn decoded candidates into final detections.

        Parameters
        ----------
        boxes_xyxy : ndarray, shape (n, 4), float
            Candidate boxes in image pixels.
        scores : ndarray, shape (n, C) or (n,), float
            Per-class scores (then ``class_ids`` is None), or one score per candidate.
        image_wh : tuple of int
            (width, height) of the image; boxes are clipped to it.
        class_ids : ndarray, shape (n,), int, optional
            Class per candidate when ``scores`` is 1-D.
        """
        boxes = np.asarray(boxes_xyxy, dtype=np.float32).reshape(-1, 4)
        sc = np.asarray(scores, dtype=np.float32)
        if boxes.shape[0] == 0:
            return Detections.empty(self._class_names)
        if class_ids is None:
            sc = sc.reshape(boxes.shape[0], -1)
            if sc.shape[1] == 0:
                return Detections.empty(self._class_names)
            cls = sc.argmax(axis=1).astype(np.int32)
            conf = sc[np.arange(sc.shape[0]), cls]
        else:
            conf = sc.reshape(-1)
            cls = np.asarray(class_ids).reshape(-1).astype(np.int32)
        keep = np.isfinite(conf) & (conf >= self.conf_threshold) & np.all(np.isfinite(boxes), axis=1)
        if self._class_filter is not None:
            keep &= np.isin(cls, self._class_filter)
        idx = np.flatnonzero(keep)
        if idx.size > MAX_NMS_CANDIDATES:
            idx = idx[np.argsort(-conf[idx], kind="stable")[:MAX_NMS_CANDIDATES]]
        w, h = image_wh
        b = boxes[idx]
        b[:, 0::2] = np.clip(b[:, 0::2], 0, w)
        b[:, 1::2] = np.clip(b[:, 1::2], 0, h)
        ok = (b[:, 2] > b[:, 0]) & (b[:, 3] > b[:, 1])
        b, c, k = b[ok], conf[idx][ok], cls[idx][ok]
        kept = nms(b, c, self.iou_threshold) if self.agnostic_nms else batched_nms(b, c, k, self.iou_threshold)
        kept = kept[: self.max_detections]
        return Detections(b[kept], np.clip(c[kept], 0.0, 1.0), k[kept], self._class_names)

    def _params_repr(self) -> str:
        return (
            f"conf_threshold={self.conf_threshold}, iou_threshold={self.iou_threshold}, "
            f"classes={self.classes!r}, max_detections={self.max_detections}"
        )
