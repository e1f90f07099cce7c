"""Missing and corrupt model files, backend choice, and the ultralytics adapter (with a stand-in module)."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from hybridfocus.detect import (
    NanoDetDetector,
    UltralyticsDetector,
    YoloOnnxDetector,
    default_model_path,
    load_detector,
)


def test_missing_model_files(tmp_path):
    missing = tmp_path / "nope.onnx"
    with pytest.raises(FileNotFoundError, match="not found"):
        load_detector(missing)
    with pytest.raises(FileNotFoundError, match="not found"):
        NanoDetDetector(missing)
    with pytest.raises(FileNotFoundError, match="not found"):
        YoloOnnxDetector(missing)
    with pytest.raises(FileNotFoundError, match="does not download"):
        load_detector(tmp_path / "yolov8n.pt")
    with pytest.raises(ValueError, match="directory"):
        load_detector(tmp_path)


def test_corrupt_model_files(tmp_path):
    empty = tmp_path / "empty.onnx"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="empty"):
        load_detector(empty)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(ValueError, match="corrupt"):
        load_detector(junk)
    truncated = tmp_path / "truncated.onnx"
    with open(default_model_path(), "rb") as fh:
        truncated.write_bytes(fh.read(200_000))
    with pytest.raises(ValueError, match="corrupt"):
        load_detector(truncated)
    with pytest.raises(ValueError, match="corrupt"):
        NanoDetDetector(truncated)


def test_unsupported_file_type_and_backend(tmp_path):
    weird = tmp_path / "model.tflite"
    weird.write_bytes(b"xx")
    with pytest.raises(ValueError, match="unsupported model file type"):
        load_detector(weird)
    with pytest.raises(ValueError, match="backend must be one of"):
        load_detector(backend="tensorrt")
    with pytest.raises(ValueError, match="needs a model_path"):
        load_detector(backend="yolo")


def test_yolo_model_is_not_nanodet(make_const_model):
    path = make_const_model(np.zeros((1, 84, 100), np.float32))
    with pytest.raises(ValueError, match="not a NanoDet model"):
        NanoDetDetector(path)
    with pytest.raises(ValueError, match="not a NanoDet model"):
        load_detector(path, backend="nanodet")


def test_nanodet_is_chosen_for_the_shipped_model():
    det = load_detector(default_model_path())
    assert isinstance(det, NanoDetDetector) and det.input_hw == (416, 416) and det.reg_max == 10


def test_pt_without_ultralytics_gives_the_install_hint(tmp_path, monkeypatch):
    weights = tmp_path / "best.pt"
    weights.write_bytes(b"fake weights")
    monkeypatch.setitem(sys.modules, "ultralytics", None)  # makes `import ultralytics` fail
    with pytest.raises(ImportError, match=r"hybridfocus\[ultralytics\]"):
        load_detector(weights)


class _FakeTensor:
    def __init__(self, a):
        self.a = np.asarray(a)

    def cpu(self):
        return self

    def numpy(self):
        return self.a


class _FakeYOLO:
    calls: list = []

    def __init__(self, path):
        if "broken" in path:
            raise RuntimeError("invalid load key")
        self.names = {0: "person", 1: "bottle"}

    def predict(self, image, **kwargs):
        _FakeYOLO.calls.append((image.shape, kwargs))
        boxes = types.SimpleNamespace(
            xyxy=_FakeTensor([[10, 10, 50, 60], [12, 10, 50, 60], [0, 0, 500, 20]]),
            conf=_FakeTensor([0.9, 0.8, 0.5]),
            cls=_FakeTensor([1.0, 1.0, 0.0]),
        )
        return [types.SimpleNamespace(boxes=boxes)]


def test_ultralytics_adapter_with_a_stand_in(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ultralytics", types.SimpleNamespace(YOLO=_FakeYOLO))
    weights = tmp_path / "best.pt"
    weights.write_bytes(b"fake weights")
    det = load_detector(weights, classes="bottle", conf_threshold=0.4, iou_threshold=0.6)
    assert isinstance(det, UltralyticsDetector)
    assert det.class_names == ("person", "bottle")
    dets = det.detect(np.zeros((100, 200, 3), np.uint8))
    assert dets.labels == ["bottle"]  # the second bottle is suppressed, the person filtered out
    np.testing.assert_allclose(dets.xyxy, [[10, 10, 50, 60]])
    shape, kwargs = _FakeYOLO.calls[-1]
    assert shape == (100, 200, 3)
    assert kwargs["conf"] == 0.4 and kwargs["iou"] == 0.6 and kwargs["classes"] == [1] and kwargs["verbose"] is False
    every = UltralyticsDetector(weights).detect(np.zeros((100, 200, 3), np.uint8))
    np.testing.assert_allclose(every.xyxy[every.class_id == 0], [[0, 0, 200, 20]])  # clipped to the image
    broken = tmp_path / "broken.pt"
    broken.write_bytes(b"x")
    with pytest.raises(ValueError, match="ultralytics cannot load"):
        UltralyticsDetector(broken)
