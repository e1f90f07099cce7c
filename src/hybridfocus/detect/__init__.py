"""Object detectors for the top-down focus (L3 adapter).

Every backend implements the :class:`Detector` protocol, ``detect(image_bgr) -> Detections``,
with a score threshold, NMS IoU and class filter:

- :class:`NanoDetDetector`: NanoDet-m COCO-80 on onnxruntime, shipped with the package and
  the default (works offline);
- :class:`YoloOnnxDetector`: YOLOv8 / YOLO11 ONNX exports (output [1, 4 + classes, N]);
- :class:`UltralyticsDetector`: ultralytics ``.pt`` models (optional extra).

:func:`load_detector` picks the backend from the model file. onnxruntime, OpenCV and
ultralytics are imported only when a detector is built or run.

Examples
--------
>>> from hybridfocus.detect import load_detector            # doctest: +SKIP
>>> detector = load_detector(classes="bottle,cup")            # doctest: +SKIP
>>> dets = detector.detect(image_bgr)                          # doctest: +SKIP
"""

from __future__ import annotations

from .base import Detector, DetectorBase, as_bgr_image
from .coco import COCO_ALIASES, COCO_CLASSES, canonical_coco_name
from .factory import BACKENDS, load_detector
from .nanodet import NanoDetDetector, default_model_path
from .nms import batched_nms, box_iou, nms
from .ultralytics_backend import UltralyticsDetector
from .yolo_onnx import YoloOnnxDetector, letterbox, load_class_names, parse_names

__all__ = [
    "Detector",
    "DetectorBase",
    "as_bgr_image",
    "load_detector",
    "BACKENDS",
    "NanoDetDetector",
    "YoloOnnxDetector",
    "UltralyticsDetector",
    "default_model_path",
    "COCO_CLASSES",
    "COCO_ALIASES",
    "canonical_coco_name",
    "nms",
    "batched_nms",
    "box_iou",
    "letterbox",
    "load_class_names",
    "parse_names",
]
