"""Generic YOLOv8 / YOLO11 ONNX exports on onnxruntime (``yolo export format=onnx``).

What users with their own trained models bring. The export contract:

- input ``images`` 1 x 3 x H x W float32 (float16 for ``half=True`` exports): the image
  letterboxed to H x W (aspect kept, grey 114 padding, centred), RGB, scaled to [0, 1];
- output [1, 4 + C, N] (N = 8400 at 640 x 640): rows 0..3 are box centre x, y, width and
  height in input pixels, rows 4.. the C class scores (sigmoid already applied); no
  objectness. The transposed [1, N, 4 + C] layout and the end-to-end layout [1, K, 6]
  (x0, y0, x1, y1, score, class; ``nms=True`` exports, YOLOv10/YOLO26) are accepted too;
- class names: the ``names`` entry of the ONNX metadata that ultralytics writes
  (``"{0: 'person', 1: 'bicycle', ...}"``), or a names file (``.txt``/``.names``: one per
  line; ``.json``: list or ``{id: name}``; ``.yaml``/``.yml``: the ``names:`` key of a
  ultralytics dataset file), or a sequence passed in. Without names an 80-class model is
  taken to be COCO and other models get ``class0``, ``class1``, ...
"""

from __future__ import annotations

import ast
import json
import logging
import os
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .._fileerrors import reading
from ..types import Detections
from ._onnx import PicklableSession, check_image_input, check_model_file, model_metadata, open_session
from .base import DEFAULT_CONF, DetectorBase
from .coco import COCO_CLASSES

__all__ = ["YoloOnnxDetector", "load_class_names", "parse_names", "letterbox", "LAYOUTS"]

logger = logging.getLogger(__name__)

LAYOUTS = ("auto", "channels_first", "channels_last", "end2end")
_PAD_VALUE = 114
_DEFAULT_IMGSZ = 640

NamesSpec = Sequence[str] | Mapping[int, str] | str | os.PathLike | None


def parse_names(value: Any) -> tuple[str, ...]:
    """Class names from a list, an ``{id: name}`` mapping, or its string form (ONNX metadata).

    Returns
    -------
    tuple of str
        Names by class id; ids missing from a mapping are named ``class<i>``.
    """
    if isinstance(value, str):
        text = value.strip()
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            try:
                value = json.loads(text)
            except ValueError as exc:
                raise ValueError(f"cannot parse class names from {text[:80]!r}") from exc
    if isinstance(value, Mapping):
        try:
            mapping = {int(k): str(v) for k, v in value.items()}
        except (TypeError, ValueError) as exc:
            raise ValueError("class-name mapping keys must be integer class ids") from exc
        if not mapping:
            raise ValueError("class-name mapping is empty")
        if min(mapping) < 0:
            raise ValueError(f"class ids must be >= 0, got {min(mapping)}")
        return tuple(mapping.get(i, f"class{i}") for i in range(max(mapping) + 1))
    if isinstance(value, (list, tuple)):
        if not value:
            raise ValueError("class-name list is empty")
        return tuple(str(v) for v in value)
    raise ValueError(f"class names must be a list or an {{id: name}} mapping, got {type(value).__name__}")


def _strip_yaml_scalar(text: str) -> str:
    text = text.split(" #", 1)[0].strip()
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        text = text[1:-1]
    return text


def _names_from_yaml(text: str, path: Path) -> tuple[str, ...]:
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if not line.startswith("names:"):
            continue
        rest = line[len("names:"):].strip()
        if rest.startswith(("[", "{")):
            inner = rest.strip("[]{}")
            parts = [_strip_yaml_scalar(p) for p in inner.split(",") if p.strip()]
            if rest.startswith("{"):
                return parse_names({int(k.strip()): _strip_yaml_scalar(v) for k, v in (p.split(":", 1) for p in parts)})
            return parse_names(parts)
        items: list[str] = []
        mapping: dict[int, str] = {}
        for sub in lines[i + 1:]:
            if not sub.strip() or sub.lstrip().startswith("#"):
                continue
            if not sub[:1].isspace() and not sub.startswith("-"):
                break
            entry = sub.strip()
            if entry.startswith("- "):
                items.append(_strip_yaml_scalar(entry[2:]))
            elif ":" in entry:
                key, val = entry.split(":", 1)
                mapping[int(key.strip())] = _strip_yaml_scalar(val)
        if mapping:
            return parse_names(mapping)
        if items:
            return parse_names(items)
    raise ValueError(f"names file {path} has no 'names:' list or mapping")


def load_class_names(path: str | os.PathLike) -> tuple[str, ...]:
    """Read class names from a ``.txt``/``.names``, ``.json`` or ``.yaml``/``.yml`` file.

    Raises
    ------
    FileNotFoundError
        If the file is missing.
    ValueError
        If no names can be read from it.
    """
    p = check_model_file(path, "class-names")
    with reading(p, "class-names file", "give one name per line (.txt), a JSON list or a YAML 'names:' map"):
        return _load_class_names(p)


def _load_class_names(p: Path) -> tuple[str, ...]:
    text = p.read_text(encoding="utf-8")
    suffix = p.suffix.lower()
    if suffix == ".json":
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise ValueError(f"names file {p} is not valid JSON: {exc}") from exc
        if isinstance(data, Mapping) and "names" in data:
            data = data["names"]
        return parse_names(data)
    if suffix in (".yaml", ".yml"):
        return _names_from_yaml(text, p)
    names = [line.strip() for line in text.splitlines()]
    while names and not names[-1]:
        names.pop()
    if not names:
        raise ValueError(f"names file {p} holds no class names")
    return tuple(names)


def letterbox(image_bgr: np.ndarray, size_hw: tuple[int, int]) -> tuple[np.ndarray, float, tuple[int, int]]:
    """Resize keeping the aspect ratio and pad (value 114) to ``size_hw``, centred.

    Returns
    -------
    canvas : ndarray, shape (H, W, 3), uint8
    scale : float
        Input pixels per image pixel.
    pad_xy : tuple of int
        Left and top padding in input pixels.
    """
    import cv2

    h, w = image_bgr.shape[:2]
    out_h, out_w = size_hw
    scale = min(out_h / h, out_w / w)
    new_w, new_h = max(1, int(round(w * scale))), max(1, int(round(h * scale)))
    resized = image_bgr if (new_w, new_h) == (w, h) else cv2.resize(image_bgr, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
    left = int(round((out_w - new_w) / 2 - 0.1))
    top = int(round((out_h - new_h) / 2 - 0.1))
    canvas = np.full((out_h, out_w, 3), _PAD_VALUE, dtype=np.uint8)
    canvas[top:top + new_h, left:left + new_w] = resized
    return canvas, scale, (left, top)


def _imgsz(value: Any) -> tuple[int, int] | None:
    if value is None:
        return None
    if isinstance(value, str):
        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            return None
    if isinstance(value, (int, np.integer)):
        return int(value), int(value)
    if isinstance(value, (list, tuple)) and len(value) == 2:
        return int(value[0]), int(value[1])
    return None


class YoloOnnxDetector(PicklableSession, DetectorBase):
    """YOLOv8 / YOLO11 (and end-to-end) ONNX exports on onnxruntime.

    Parameters
    ----------
    model_path : str or path-like
        The ``.onnx`` export.
    names : sequence of str, mapping, str or path-like, optional
        Class names, a names file, or None to read the ONNX metadata (see module docs).
    conf_threshold, iou_threshold, classes, max_detections, agnostic_nms
        See :class:`~hybridfocus.detect.base.DetectorBase`.
    imgsz : int or (int, int), optional
        Input (height, width) for exports with dynamic input shapes; default the
        ``imgsz`` metadata, else 640.
    layout : {"auto", "channels_first", "channels_last", "end2end"}
        Output layout; ``auto`` infers it from the output shape and the class count.
    intra_op_num_threads : int
        onnxruntime intra-op threads (default 1: one core).
    providers : sequence of str, optional
        onnxruntime execution providers (default CPU).

    Raises
    ------
    FileNotFoundError
        If the model or names file is missing.
    ValueError
        If the model is corrupt, its output layout is not a YOLO layout, or the names do not
        match the model's class count.
    """

    def __init__(
        self,
        model_path: str | os.PathLike,
        *,
        names: NamesSpec = None,
        conf_threshold: float = DEFAULT_CONF,
        iou_threshold: float = 0.5,
        classes: str | int | Iterable[str | int] | None = None,
        max_detections: int = 100,
        agnostic_nms: bool = False,
        imgsz: int | tuple[int, int] | None = None,
        layout: str = "auto",
        intra_op_num_threads: int = 1,
        providers: Sequence[str] | None = None,
        _session: Any = None,
    ) -> None:
        super().__init__(
            conf_threshold=conf_threshold,
            iou_threshold=iou_threshold,
            classes=classes,
            max_detections=max_detections,
            agnostic_nms=agnostic_nms,
        )
        if layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {list(LAYOUTS)}, got {layout!r}")
        self.model_path = Path(model_path)
        self.intra_op_num_threads = intra_op_num_threads
        self._providers = None if providers is None else list(providers)
        if _session is None:
            _session = open_session(self.model_path, intra_op_num_threads=intra_op_num_threads, providers=providers)
        self._session = _session
        meta = model_metadata(_session)
        self.metadata = meta

        inputs = _session.get_inputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4:
            raise ValueError(
                f"{self.model_path} is not a YOLO export: expected one 1x3xHxW input, got "
                f"{[(i.name, i.shape) for i in inputs]}"
            )
        inp = inputs[0]
        check_image_input(inp, self.model_path, "YOLO", ("tensor(float)", "tensor(float16)"))
        self._input_name = inp.name
        self._input_dtype = np.float16 if "float16" in inp.type else np.float32
        fixed = inp.shape[2:]
        if all(isinstance(d, int) and d > 0 for d in fixed):
            self.input_hw = (int(fixed[0]), int(fixed[1]))
            wanted = _imgsz(imgsz)
            if wanted is not None and wanted != self.input_hw:
                raise ValueError(f"imgsz={imgsz} does not match the model's fixed input size {self.input_hw}")
        else:
            self.input_hw = _imgsz(imgsz) or _imgsz(meta.get("imgsz")) or (_DEFAULT_IMGSZ, _DEFAULT_IMGSZ)

        outputs = _session.get_outputs()
        out_shape = list(outputs[0].shape)
        if len(out_shape) != 3:
            raise ValueError(
                f"{self.model_path} is not a YOLOv8/YOLO11 detection export: expected an output "
                f"[1, 4 + classes, N], got {[(o.name, o.shape) for o in outputs]}"
            )

        if names is None and "names" in meta:
            self._names: tuple[str, ...] | None = parse_names(meta["names"])
            self.names_source = "onnx metadata"
        elif names is None:
            self._names = None
            self.names_source = "default"
        elif isinstance(names, (str, os.PathLike)):
            self._names = load_class_names(names)
            self.names_source = str(names)
        else:
            self._names = parse_names(list(names) if not isinstance(names, Mapping) else names)
            self.names_source = "argument"
        self._layout_arg = layout
        self.layout: str | None = None
        if all(isinstance(d, int) for d in out_shape[1:]):
            self._resolve_layout(tuple(out_shape))
        elif self._names is not None:  # dynamic output shape: the layout is settled on the first image
            self._set_class_names(self._names)

    # -- layout and names ------------------------------------------------------------
    def _resolve_layout(self, shape: tuple) -> None:
        _, a, b = shape
        nc = len(self._names) if self._names is not None else None
        layout = self._layout_arg
        if layout == "auto":
            if nc is not None and a == 4 + nc:
                layout = "channels_first"
            elif b == 6 and a > b:
                layout = "end2end"
            elif nc is not None and b == 4 + nc:
                layout = "channels_last"
            elif nc is None:
                layout = "channels_first" if a < b else "channels_last"
            else:
                raise ValueError(
                    f"{self.model_path}: output shape {list(shape)} fits neither [1, 4 + {nc}, N] nor "
                    f"[1, N, 4 + {nc}] for {nc} class names ({self.names_source}); wrong names file?"
                )
        if layout == "end2end":
            model_nc = nc
        else:
            model_nc = (a if layout == "channels_first" else b) - 4
            if model_nc < 1:
                raise ValueError(f"{self.model_path}: output shape {list(shape)} has no class channels")
        if self._names is None:
            if model_nc is None or model_nc == len(COCO_CLASSES):
                names = COCO_CLASSES
                logger.info("%s has no class names; assuming COCO-80", self.model_path)
            else:
                names = tuple(f"class{i}" for i in range(model_nc))
                logger.warning("%s has no class names; using class0..class%d", self.model_path, model_nc - 1)
        else:
            names = self._names
            if model_nc is not None and len(names) != model_nc:
                raise ValueError(
                    f"{self.model_path}: {len(names)} class names ({self.names_source}) but the model "
                    f"outputs {model_nc} classes"
                )
        self.layout = layout
        self._warned_logits = False
        self._set_class_names(names)

    # -- inference ---------------------------------------------------------------------
    def preprocess(self, image_bgr: np.ndarray) -> tuple[np.ndarray, float, tuple[int, int]]:
        """Letterbox, BGR->RGB, scale to [0, 1]: ((1, 3, H_in, W_in) tensor, scale, (left, top))."""
        canvas, scale, pad = letterbox(image_bgr, self.input_hw)
        x = canvas[:, :, ::-1].transpose(2, 0, 1)[None].astype(self._input_dtype)
        x *= self._input_dtype(1.0 / 255.0)
        return np.ascontiguousarray(x), scale, pad

    def _detect(self, image_bgr: np.ndarray) -> Detections:
        x, scale, (left, top) = self.preprocess(image_bgr)
        out = np.asarray(self._session.run(None, {self._input_name: x})[0], dtype=np.float32)
        if out.ndim != 3:
            raise ValueError(f"{self.model_path}: the model returned an output of shape {out.shape}, expected 3-D")
        if self.layout is None:
            self._resolve_layout(out.shape)
        pred = out[0]
        h, w = image_bgr.shape[:2]
        if self.layout == "end2end":
            boxes = pred[:, :4].copy()
            scores, cls = pred[:, 4], np.rint(pred[:, 5])
            valid = (cls >= 0) & (cls < len(self.class_names))
            boxes, scores, cls = boxes[valid], scores[valid], cls[valid].astype(np.int32)
        else:
            if self.layout == "channels_first":
                pred = pred.T
            cand = pred[:, 4:]
            if cand.size and (cand.min() < 0.0 or cand.max() > 1.0):
                if not self._warned_logits:
                    logger.warning("%s outputs class scores outside [0, 1]; applying a sigmoid", self.model_path)
                    self._warned_logits = True
                cand = 1.0 / (1.0 + np.exp(-cand))
            best = cand.max(axis=1)
            keep = np.flatnonzero(best >= self.conf_threshold)
            xywh = pred[keep, :4]
            boxes = np.concatenate([xywh[:, :2] - xywh[:, 2:] / 2, xywh[:, :2] + xywh[:, 2:] / 2], axis=1)
            scores, cls = cand[keep], None
        boxes = (boxes - np.array([left, top, left, top], dtype=np.float32)) / np.float32(scale)
        return self._postprocess(boxes, scores, (w, h), class_ids=cls)

    def __repr__(self) -> str:
        return f"YoloOnnxDetector(model_path={str(self.model_path)!r}, layout={self.layout!r}, {self._params_repr()})"
