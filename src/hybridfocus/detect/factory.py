"""``load_detector``: pick a backend from the model file's type and outputs."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any, Iterable, Sequence

from ._onnx import check_model_file, open_session, output_shapes
from .base import DEFAULT_CONF, DetectorBase
from .nanodet import NanoDetDetector, is_nanodet_layout
from .ultralytics_backend import UltralyticsDetector
from .yolo_onnx import NamesSpec, YoloOnnxDetector

__all__ = ["load_detector", "BACKENDS"]

logger = logging.getLogger(__name__)

BACKENDS = ("auto", "nanodet", "yolo", "ultralytics")
_TORCH_SUFFIXES = (".pt", ".pth")


def load_detector(
    model_path: str | os.PathLike | None = None,
    *,
    backend: str = "auto",
    names: NamesSpec = None,
    conf_threshold: float = DEFAULT_CONF,
    iou_threshold: float = 0.5,
    classes: str | int | Iterable[str | int] | None = None,
    max_detections: int = 100,
    intra_op_num_threads: int = 1,
    providers: Sequence[str] | None = None,
    **backend_kwargs: Any,
) -> DetectorBase:
    """Build a detector for a model file, choosing the backend by file type and outputs.

    Parameters
    ----------
    model_path : str or path-like, optional
        ``None``: the NanoDet-m COCO model shipped with the package. ``.pt``/``.pth``:
        ultralytics (optional extra). ``.onnx``: NanoDet when the outputs are NanoDet's
        per-stride score/box pairs, else a YOLOv8/YOLO11 export ([1, 4 + classes, N]).
    backend : {"auto", "nanodet", "yolo", "ultralytics"}
        Force a backend instead of inferring it.
    names : sequence, mapping, str or path-like, optional
        Class names or a names file (YOLO ONNX), or the class names of a NanoDet model with a
        class count other than 80. Ignored (with a warning) by ultralytics, whose models carry
        their names.
    conf_threshold, iou_threshold, classes, max_detections
        Post-processing (see :class:`~hybridfocus.detect.base.DetectorBase`).
    intra_op_num_threads : int
        onnxruntime intra-op threads for the ONNX backends (default 1).
    providers : sequence of str, optional
        onnxruntime execution providers (default CPU).
    **backend_kwargs
        Passed on to the backend class (e.g. ``imgsz``, ``layout``, ``device``).

    Returns
    -------
    DetectorBase
        A :class:`NanoDetDetector`, :class:`YoloOnnxDetector` or :class:`UltralyticsDetector`.

    Raises
    ------
    FileNotFoundError
        If the model (or names) file is missing.
    ValueError
        If the file is corrupt, of an unknown type, or has outputs no backend understands.
    ImportError
        For ``.pt`` files when ultralytics is not installed.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    common = dict(
        conf_threshold=conf_threshold,
        iou_threshold=iou_threshold,
        classes=classes,
        max_detections=max_detections,
    )
    if model_path is None:
        if backend not in ("auto", "nanodet"):
            raise ValueError(f"backend={backend!r} needs a model_path; only NanoDet ships with the package")
        return NanoDetDetector(
            None,
            class_names=None if names is None else _names_for_nanodet(names),  # a names file too, as for a model_path
            intra_op_num_threads=intra_op_num_threads,
            providers=providers,
            **common,
            **backend_kwargs,
        )
    suffix = Path(model_path).suffix.lower()
    if backend == "ultralytics" or (backend == "auto" and suffix in _TORCH_SUFFIXES):
        if names is not None:
            logger.warning("names are ignored for ultralytics models (they carry their own)")
        return UltralyticsDetector(model_path, **common, **backend_kwargs)
    path = check_model_file(model_path, "model")
    if backend == "auto" and suffix != ".onnx":
        raise ValueError(
            f"unsupported model file type {suffix or '(no suffix)'!r} for {path}: expected .onnx "
            "(NanoDet or a YOLOv8/YOLO11 export) or .pt/.pth (ultralytics)"
        )
    session = open_session(path, intra_op_num_threads=intra_op_num_threads, providers=providers)
    shapes = [s for _, s in output_shapes(session)]
    if backend == "auto":
        if is_nanodet_layout(shapes):
            backend = "nanodet"
        elif shapes and len(shapes[0]) == 3:
            backend = "yolo"
        else:
            raise ValueError(
                f"{path}: cannot tell which detector this is from its outputs {output_shapes(session)}; "
                "expected NanoDet ([1, N, classes] + [1, N, 4*(reg_max+1)] per stride) or a YOLOv8/YOLO11 "
                "export ([1, 4 + classes, N])"
            )
    if backend == "yolo" and is_nanodet_layout(shapes):
        raise ValueError(f"{path} has NanoDet's outputs (score/box pairs per stride), not a YOLO export's: "
                         "use backend='nanodet' or 'auto'")
    logger.info("loading %s with the %s backend", path, backend)
    if backend == "nanodet":
        names_list = None if names is None else _names_for_nanodet(names)
        return NanoDetDetector(
            path, class_names=names_list, intra_op_num_threads=intra_op_num_threads, _session=session,
            **common, **backend_kwargs,
        )
    return YoloOnnxDetector(
        path, names=names, intra_op_num_threads=intra_op_num_threads, _session=session, **common, **backend_kwargs
    )


def _names_for_nanodet(names: NamesSpec) -> tuple[str, ...]:
    from .yolo_onnx import load_class_names, parse_names

    if isinstance(names, (str, os.PathLike)):
        return load_class_names(Path(names))
    return parse_names(names if isinstance(names, dict) else list(names))  # type: ignore[arg-type]
