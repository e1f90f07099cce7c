"""The YOLOv8/YOLO11 export decoder against tiny ONNX graphs with known outputs."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from hybridfocus.detect import YoloOnnxDetector, letterbox, load_class_names, load_detector, parse_names

NAMES_META = "{0: 'bottle', 1: 'cup', 2: 'person'}"

# Candidates in the 64 x 64 input (cx, cy, w, h, score_bottle, score_cup, score_person)
CANDIDATES = np.array(
    [
        [32, 32, 20, 10, 0.9, 0.1, 0.0],  # bottle
        [33, 32, 20, 10, 0.8, 0.0, 0.0],  # bottle, suppressed by the first (IoU ~0.9)
        [32, 32, 20, 10, 0.0, 0.7, 0.0],  # cup on the same box: another class, kept
        [10, 40, 8, 8, 0.0, 0.0, 0.2],    # below conf
        [60, 20, 10, 10, 0.0, 0.0, 0.6],  # person, partly outside the image: clipped
    ],
    dtype=np.float32,
)
# A 128 x 64 (w x h) image letterboxes to 64 x 32 at scale 0.5 with 16 px top padding.
IMAGE = np.zeros((64, 128, 3), np.uint8)
EXPECTED_XYXY = np.array([[44, 22, 84, 42], [44, 22, 84, 42], [110, 0, 128, 18]], np.float32)
EXPECTED_LABELS = ["bottle", "cup", "person"]
EXPECTED_CONF = np.array([0.9, 0.7, 0.6], np.float32)


PADDED = np.concatenate([CANDIDATES, np.zeros((11, 7), np.float32)])  # N = 16 > 4 + classes, as in real exports


def channels_first() -> np.ndarray:
    return PADDED.T[None].copy()  # [1, 4 + 3, 16]


def check_expected(dets):
    assert dets.labels == EXPECTED_LABELS
    np.testing.assert_allclose(dets.confidence, EXPECTED_CONF, rtol=1e-6)
    np.testing.assert_allclose(dets.xyxy, EXPECTED_XYXY, atol=1e-4)


def test_decodes_channels_first_with_metadata_names(make_const_model):
    path = make_const_model(channels_first(), metadata={"names": NAMES_META, "imgsz": "[64, 64]"})
    det = load_detector(path)
    assert isinstance(det, YoloOnnxDetector)
    assert det.layout == "channels_first" and det.class_names == ("bottle", "cup", "person")
    assert det.names_source == "onnx metadata"
    check_expected(det.detect(IMAGE))


def test_transposed_layout(make_const_model):
    path = make_const_model(PADDED[None].copy(), metadata={"names": NAMES_META})
    det = YoloOnnxDetector(path)
    assert det.layout == "channels_last"
    check_expected(det.detect(IMAGE))


def test_end2end_layout(make_const_model):
    xyxy = np.concatenate([CANDIDATES[:, :2] - CANDIDATES[:, 2:4] / 2, CANDIDATES[:, :2] + CANDIDATES[:, 2:4] / 2], 1)
    score = CANDIDATES[:, 4:].max(1, keepdims=True)
    cls = CANDIDATES[:, 4:].argmax(1)[:, None].astype(np.float32)
    rows = np.concatenate([xyxy, score, cls], 1)
    rows = np.concatenate([rows, np.zeros((5, 6), np.float32)])  # padding rows of an end-to-end export
    det = YoloOnnxDetector(make_const_model(rows[None]), names=["bottle", "cup", "person"])
    assert det.layout == "end2end"
    check_expected(det.detect(IMAGE))


def test_class_filter_threshold_and_agnostic(make_const_model):
    path = make_const_model(channels_first(), metadata={"names": NAMES_META})
    cups = YoloOnnxDetector(path, classes="cup")
    assert cups.detect(IMAGE).labels == ["cup"]
    assert YoloOnnxDetector(path, conf_threshold=0.85).detect(IMAGE).labels == ["bottle"]
    assert YoloOnnxDetector(path, agnostic_nms=True).detect(IMAGE).labels == ["bottle", "person"]
    assert YoloOnnxDetector(path, max_detections=1).detect(IMAGE).labels == ["bottle"]
    assert len(YoloOnnxDetector(path, conf_threshold=0.95).detect(IMAGE)) == 0
    low = YoloOnnxDetector(path, conf_threshold=0.15).detect(IMAGE)
    assert "person" in low.labels and len(low) == 4


def test_names_files(make_const_model, tmp_path):
    path = make_const_model(channels_first())
    txt = tmp_path / "names.txt"
    txt.write_text("bottle\ncup\nperson\n\n")
    js = tmp_path / "names.json"
    js.write_text(json.dumps({"0": "bottle", "1": "cup", "2": "person"}))
    yml = tmp_path / "data.yaml"
    yml.write_text("path: ../data\nnames:\n  0: bottle\n  1: 'cup'\n  2: person  # people\nnc: 3\n")
    yml2 = tmp_path / "data2.yml"
    yml2.write_text("names: [bottle, 'cup', \"person\"]\n")
    yml3 = tmp_path / "data3.yaml"
    yml3.write_text("names:\n- bottle\n- cup\n- person\n")
    for f in (txt, js, yml, yml2, yml3):
        assert load_class_names(f) == ("bottle", "cup", "person"), f
        check_expected(YoloOnnxDetector(path, names=f).detect(IMAGE))
    check_expected(load_detector(path, names=str(txt)).detect(IMAGE))


def test_no_names_uses_generic_names(make_const_model, caplog):
    with caplog.at_level(logging.WARNING, logger="hybridfocus.detect.yolo_onnx"):
        det = YoloOnnxDetector(make_const_model(channels_first()))
    assert det.class_names == ("class0", "class1", "class2")
    assert "no class names" in caplog.text
    assert det.detect(IMAGE).labels == ["class0", "class1", "class2"]


def test_eighty_classes_without_names_is_coco(make_const_model):
    out = np.zeros((1, 84, 100), np.float32)
    out[0, :4, 0] = [32, 32, 20, 20]
    out[0, 4 + 39, 0] = 0.8  # bottle
    det = YoloOnnxDetector(make_const_model(out))
    assert det.detect(np.zeros((64, 64, 3), np.uint8)).labels == ["bottle"]


def test_names_mismatch_is_an_error(make_const_model, tmp_path):
    path = make_const_model(channels_first())
    with pytest.raises(ValueError, match="2 class names"):
        YoloOnnxDetector(path, names=["a", "b"])
    empty = tmp_path / "empty.txt"
    empty.write_text("\n")
    with pytest.raises(ValueError, match="no class names"):
        YoloOnnxDetector(path, names=empty)
    with pytest.raises(FileNotFoundError, match="class-names file not found"):
        YoloOnnxDetector(path, names=tmp_path / "missing.txt")


def test_logit_scores_get_a_sigmoid(make_const_model, caplog):
    out = channels_first()
    p = np.clip(out[0, 4:], 1e-6, 1 - 1e-6)
    out[0, 4:] = np.log(p / (1 - p))
    with caplog.at_level(logging.WARNING):
        dets = YoloOnnxDetector(make_const_model(out), names=["bottle", "cup", "person"]).detect(IMAGE)
    assert "outside [0, 1]" in caplog.text
    check_expected(dets)


def test_dynamic_input_and_float16(make_const_model):
    path = make_const_model(channels_first(), input_shape=["batch", 3, "height", "width"], metadata={"imgsz": "[64, 64]", "names": NAMES_META})
    det = YoloOnnxDetector(path)
    assert det.input_hw == (64, 64)
    check_expected(det.detect(IMAGE))
    assert YoloOnnxDetector(path, imgsz=96).input_hw == (96, 96)
    half = YoloOnnxDetector(make_const_model(channels_first(), input_type="float16", metadata={"names": NAMES_META}))
    check_expected(half.detect(IMAGE))
    fixed = make_const_model(channels_first(), metadata={"names": NAMES_META})
    with pytest.raises(ValueError, match="fixed input size"):
        YoloOnnxDetector(fixed, imgsz=640)


@pytest.mark.parametrize("shape, dtype", [([1, 64, 64, 3], "float32"), ([2, 3, 64, 64], "float32"),
                                          ([1, 1, 64, 64], "float32"), ([1, 3, 64, 64], "uint8")])
def test_an_input_other_than_one_float_nchw_image_is_refused_at_load(make_const_model, shape, dtype):
    # it loaded and then failed on the first frame with onnxruntime's "Got invalid dimensions for input"
    path = make_const_model(channels_first(), input_shape=shape, input_type=dtype, metadata={"names": NAMES_META})
    with pytest.raises(ValueError, match=r"model takes one float or float16 image of 1 x 3 x H x W.*export it"):
        load_detector(path)


class _SymbolicOutputs:
    """A session proxy whose output shapes are symbolic, as in ``dynamic=True`` exports."""

    def __init__(self, session, dims):
        self._s, self._dims = session, dims

    def get_outputs(self):
        import types

        return [types.SimpleNamespace(name=o.name, shape=list(self._dims), type=o.type) for o in self._s.get_outputs()]

    def __getattr__(self, name):
        return getattr(self._s, name)


def test_dynamic_output_shape(make_const_model):
    from hybridfocus.detect._onnx import open_session

    path = make_const_model(channels_first(), metadata={"names": NAMES_META})
    session = _SymbolicOutputs(open_session(path), ["batch", 7, "anchors"])
    det = YoloOnnxDetector(path, classes="cup", _session=session)
    assert det.layout is None and det.class_filter.tolist() == [1]
    assert det.detect(IMAGE).labels == ["cup"] and det.layout == "channels_first"
    with pytest.raises(ValueError, match="unknown class"):
        YoloOnnxDetector(path, classes="cat", _session=session)
    plain = make_const_model(channels_first())
    unnamed = YoloOnnxDetector(plain, _session=_SymbolicOutputs(open_session(plain), ["batch", "c", "anchors"]))
    assert unnamed.class_names == () and unnamed.detect(IMAGE).labels == ["class0", "class1", "class2"]


def test_preprocess_letterbox_rgb_scale(make_const_model):
    det = YoloOnnxDetector(make_const_model(channels_first(), metadata={"names": NAMES_META}))
    img = np.zeros((64, 128, 3), np.uint8)
    img[:, :, 0] = 255  # blue in BGR
    x, scale, pad = det.preprocess(img)
    assert x.shape == (1, 3, 64, 64) and x.dtype == np.float32
    assert scale == 0.5 and pad == (0, 16)
    np.testing.assert_allclose(x[0, :, 0, 0], 114 / 255, rtol=1e-6)  # grey padding
    np.testing.assert_allclose(x[0, :, 32, 32], [0.0, 0.0, 1.0])  # RGB order: blue is last
    canvas, s, (left, top) = letterbox(np.zeros((100, 50, 3), np.uint8), (64, 64))
    assert canvas.shape == (64, 64, 3) and s == 0.64 and (left, top) == (16, 0)


def test_parse_names():
    assert parse_names("{0: 'a', 2: 'c'}") == ("a", "class1", "c")
    assert parse_names('["a", "b"]') == ("a", "b")
    with pytest.raises(ValueError, match="cannot parse"):
        parse_names("{not names")
    with pytest.raises(ValueError, match="empty"):
        parse_names([])


def test_unknown_output_layout_is_an_error(make_const_model):
    with pytest.raises(ValueError, match="cannot tell which detector"):
        load_detector(make_const_model(np.zeros((1, 10), np.float32)))
    with pytest.raises(ValueError, match="fits neither"):
        YoloOnnxDetector(make_const_model(np.zeros((1, 9, 9), np.float32)), names=["a", "b"])
