"""The shipped NanoDet-m model on real photos from scikit-image."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from hybridfocus.detect import COCO_CLASSES, Detector, NanoDetDetector, default_model_path, load_detector
from hybridfocus.types import Detections

NANODET_SHA256 = "4003dae18979755436bc51e56618fd664e9a9a537664cdccf6fca58ca8044b23"


def test_shipped_model_is_the_documented_file():
    path = default_model_path()
    assert path.is_file()
    assert hashlib.sha256(path.read_bytes()).hexdigest() == NANODET_SHA256
    assert (path.parent / "NOTICE-nanodet.md").is_file()


def test_coffee_gives_a_cup(nanodet, coffee_bgr):
    dets = nanodet.detect(coffee_bgr)
    assert isinstance(dets, Detections)
    assert "cup" in dets.labels
    cup = dets[np.flatnonzero(np.array(dets.labels) == "cup")[0]]
    x0, y0, x1, y1 = cup.xyxy[0]
    # the cup fills the middle of the 600 x 400 photo
    assert 100 < x0 < 250 and 300 < x1 < 500 and y0 < 60 and y1 > 300
    assert 0.35 <= cup.confidence[0] <= 1.0


def test_astronaut_gives_a_person(nanodet, astronaut_bgr):
    dets = nanodet.detect(astronaut_bgr)
    assert dets.labels[0] == "person"
    assert dets.confidence[0] > 0.5
    x0, y0, x1, y1 = dets.xyxy[0]
    assert x0 < 60 and y0 < 60 and 300 < x1 < 420 and y1 > 450


def test_preprocess_is_the_normalised_image_in_the_model_layout(nanodet, astronaut_bgr):
    import cv2

    from hybridfocus.detect.nanodet import NANODET_MEAN_BGR, NANODET_STD_BGR

    rng = np.random.default_rng(0)
    for img in (astronaut_bgr, rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)):
        x = nanodet.preprocess(img)
        h, w = nanodet.input_hw
        ref = (cv2.resize(img, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float32) - NANODET_MEAN_BGR) \
            * (1.0 / NANODET_STD_BGR)
        assert x.shape == (1, 3, h, w) and x.dtype == np.float32 and x.flags.c_contiguous
        # the same float32 values as the interleaved computation, channel by channel
        np.testing.assert_array_equal(x[0], ref.transpose(2, 0, 1))


def test_output_contract(nanodet, coffee_bgr):
    dets = nanodet.detect(coffee_bgr)
    assert dets.class_names == COCO_CLASSES
    assert dets.xyxy.dtype == np.float32 and dets.confidence.dtype == np.float32 and dets.class_id.dtype == np.int32
    h, w = coffee_bgr.shape[:2]
    assert np.all(dets.xyxy >= 0) and np.all(dets.xyxy[:, [0, 2]] <= w) and np.all(dets.xyxy[:, [1, 3]] <= h)
    assert np.all(np.diff(dets.confidence) <= 0)
    assert isinstance(nanodet, Detector)


def test_class_filter_and_threshold(coffee_bgr, astronaut_bgr, nanodet):
    cups = NanoDetDetector(classes="cup", _session=nanodet._session)
    assert set(cups.detect(coffee_bgr).labels) == {"cup"}
    assert len(cups.detect(astronaut_bgr)) == 0
    # a filtered result is a subset of the unfiltered one
    full = nanodet.detect(coffee_bgr)
    sub = cups.detect(coffee_bgr)
    assert all(any(np.allclose(b, f) for f in full.xyxy) for b in sub.xyxy)
    strict = NanoDetDetector(conf_threshold=0.99, _session=nanodet._session)
    assert len(strict.detect(coffee_bgr)) == 0
    people = NanoDetDetector(classes=["Person", 41], _session=nanodet._session)
    assert people.class_filter.tolist() == [0, 41]


def test_grayscale_and_bgra_inputs(nanodet, astronaut_bgr):
    gray = astronaut_bgr.mean(axis=2).astype(np.uint8)
    assert "person" in nanodet.detect(gray).labels
    bgra = np.dstack([astronaut_bgr, np.full(astronaut_bgr.shape[:2], 255, np.uint8)])
    np.testing.assert_allclose(nanodet.detect(bgra).xyxy, nanodet.detect(astronaut_bgr).xyxy)


def test_wrong_images_give_clear_errors(nanodet):
    with pytest.raises(TypeError, match="uint8"):
        nanodet.detect(np.zeros((48, 64, 3), np.float32))
    with pytest.raises(ValueError, match=r"H x W x 3"):
        nanodet.detect(np.zeros((48, 64, 2), np.uint8))
    with pytest.raises(ValueError, match="empty"):
        nanodet.detect(np.zeros((0, 64, 3), np.uint8))
    with pytest.raises(TypeError, match="numpy array"):
        nanodet.detect([[1, 2, 3]])


def test_blank_image_and_tiny_image(nanodet):
    assert len(nanodet.detect(np.zeros((480, 640, 3), np.uint8))) == 0
    assert isinstance(nanodet.detect(np.full((3, 5, 3), 128, np.uint8)), Detections)


def test_threads_are_configurable(astronaut_bgr):
    det = load_detector(intra_op_num_threads=2, classes="person")
    assert isinstance(det, NanoDetDetector) and det.intra_op_num_threads == 2
    assert det.detect(astronaut_bgr).labels[:1] == ["person"]
    with pytest.raises(ValueError, match="intra_op_num_threads"):
        NanoDetDetector(intra_op_num_threads=-1)


def test_bad_parameters():
    with pytest.raises(ValueError, match="conf_threshold"):
        NanoDetDetector(conf_threshold=1.5)
    with pytest.raises(ValueError, match="iou_threshold"):
        NanoDetDetector(iou_threshold=-0.1)
    with pytest.raises(ValueError, match="did you mean 'bottle'"):
        NanoDetDetector(classes="botle")
    with pytest.raises(ValueError, match="out of range"):
        NanoDetDetector(classes=[80])


def test_coco_aliases(nanodet):
    det = NanoDetDetector(classes="tvmonitor,diningtable,motorbike", _session=nanodet._session)
    assert [COCO_CLASSES[i] for i in det.class_filter] == ["tv", "dining table", "motorcycle"]


def test_a_names_file_for_the_shipped_model_is_read_as_a_file(tmp_path, astronaut_bgr):
    # the path was taken as a sequence of names: "expected 10 classes" for "coco80.txt"
    names = [f"thing{i}" for i in range(80)]
    (tmp_path / "coco80.txt").write_text("\n".join(names) + "\n")
    det = load_detector(None, names=tmp_path / "coco80.txt")
    assert det.class_names == tuple(names)
    assert det.detect(astronaut_bgr).labels[0] == "thing0"  # COCO's class 0, person, under its new name
    assert load_detector(None, names=str(tmp_path / "coco80.txt")).class_names == tuple(names)


def test_the_shipped_nanodet_forced_to_the_yolo_backend_is_refused():
    # it "loaded" with class0..class75 and found nothing
    with pytest.raises(ValueError, match="NanoDet's outputs.*backend='nanodet'"):
        load_detector(default_model_path(), backend="yolo")
