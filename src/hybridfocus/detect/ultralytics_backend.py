"""ultralytics ``.pt`` models (YOLOv8, YOLO11, ...) when the optional extra is installed.

``pip install 'hybridfocus[ultralytics]'``. ultralytics is imported only when a detector is
built. hybridfocus never downloads at run time: ``YOLO("yolov8n.pt")`` would fetch missing
weights from the internet, so the weight file must exist locally and is checked first.
"""

from __future__ import annotations

import importlib
import logging
import os
from typing import Any, Iterable

import numpy as np

from ..types import Detections
from ._onnx import check_model_file
from .base import DEFAULT_CONF, DetectorBase

__all__ = ["UltralyticsDetector", "import_ultralytics"]

logger = logging.getLogger(__name__)

_INSTALL_HINT = "pip install 'hybridfocus[ultralytics]' (or: pip install ultralytics)"


def import_ultralytics() -> Any:
    """Import ultralytics, or raise ImportError with the install hint."""
    try:
        return importlib.import_module("ultralytics")
    except ImportError as exc:
        raise ImportError(f"loading .pt models needs the optional dependency ultralytics: {_INSTALL_HINT}") from exc


def _to_numpy(x: Any) -> np.ndarray:
    if hasattr(x, "cpu"):
        x = x.cpu()
    if hasattr(x, "numpy"):
        x = x.numpy()
    return np.asarray(x)


class UltralyticsDetector(DetectorBase):
    """Detector over an ultralytics model (``ultralytics.YOLO``).

    Parameters
    ----------
    model_path : str or path-like
        Local weight file (``.pt``); it is never downloaded.
    conf_threshold, iou_threshold, classes, max_detections, agnostic_nms
        See :class:`~hybridfocus.detect.base.DetectorBase`; passed to ultralytics' predictor
        and applied again by the shared post-processing.
    device : str
        Torch device, default ``"cpu"``.
    imgsz : int
        Inference size, default 640.

    Raises
    ------
    FileNotFoundError
        If the weight file is missing (with a note on offline use).
    ImportError
        If ultralytics is not installed (with the install hint).
    ValueError
        If ultralytics cannot load the file.
    """

    def __init__(
        self,
        model_path: str | os.PathLike,
        *,
        conf_threshold: float = DEFAULT_CONF,
        iou_threshold: float = 0.5,
        classes: str | int | Iterable[str | int] | None = None,
        max_detections: int = 100,
        agnostic_nms: bool = False,
        device: str = "cpu",
        imgsz: int = 640,
    ) -> None:
        super().__init__(
            conf_threshold=conf_threshold,
            iou_threshold=iou_threshold,
            classes=classes,
            max_detections=max_detections,
            agnostic_nms=agnostic_nms,
        )
        try:
            self.model_path = check_model_file(model_path, "ultralytics weight")
        except FileNotFoundError as exc:
            raise FileNotFoundError(
                f"{exc}; hybridfocus does not download weights at run time: download or export them "
                "first (e.g. on a machine with internet: `yolo export model=yolov8n.pt format=onnx`) "
                "and pass the local path"
            ) from None
        self.device = device
        self.imgsz = int(imgsz)
        ultralytics = import_ultralytics()
        try:
            self._model = ultralytics.YOLO(str(self.model_path))
        except Exception as exc:  # ultralytics raises many types for bad files
            raise ValueError(f"ultralytics cannot load {self.model_path}: {exc}") from exc
        names = getattr(self._model, "names", None)
        if isinstance(names, dict):
            names = [names.get(i, f"class{i}") for i in range(max(names) + 1)] if names else None
        if not names:
            raise ValueError(f"{self.model_path} carries no class names (model.names is empty)")
        self._set_class_names(names)

    def _detect(self, image_bgr: np.ndarray) -> Detections:
        kwargs: dict[str, Any] = dict(
            conf=self.conf_threshold,
            iou=self.iou_threshold,
            imgsz=self.imgsz,
            device=self.device,
            max_det=self.max_detections,
            agnostic_nms=self.agnostic_nms,
            verbose=False,
        )
        if self.class_filter is not None:
            kwargs["classes"] = [int(c) for c in self.class_filter]
        results = self._model.predict(image_bgr, **kwargs)  # numpy input is taken as BGR
        h, w = image_bgr.shape[:2]
        if not results or getattr(results[0], "boxes", None) is None:
            return Detections.empty(self.class_names)
        boxes = results[0].boxes
        xyxy = _to_numpy(boxes.xyxy).astype(np.float32).reshape(-1, 4)
        conf = _to_numpy(boxes.conf).astype(np.float32).reshape(-1)
        cls = _to_numpy(boxes.cls).astype(np.int32).reshape(-1)
        return self._postprocess(xyxy, conf, (w, h), class_ids=cls)

    def __repr__(self) -> str:
        return f"UltralyticsDetector(model_path={str(self.model_path)!r}, {self._params_repr()})"
