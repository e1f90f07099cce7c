"""`hybridfocus detect` on a small image folder and a small video."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from hybridfocus.cli import main
from hybridfocus.detect import NanoDetDetector

import cv2

HEADER = ["frame", "class", "confidence", "x0_px", "y0_px", "x1_px", "y1_px"]


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


@pytest.fixture
def image_folder(tmp_path, coffee_bgr, astronaut_bgr):
    folder = tmp_path / "images"
    folder.mkdir()
    cv2.imwrite(str(folder / "b_coffee.jpg"), coffee_bgr)
    cv2.imwrite(str(folder / "a_astronaut.png"), cv2.resize(astronaut_bgr, (256, 256)))
    (folder / "notes.txt").write_text("not an image")
    return folder


@pytest.fixture
def small_video(tmp_path, coffee_bgr):
    path = tmp_path / "clip.mp4"
    frame = cv2.resize(coffee_bgr, (240, 160))
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 5.0, (240, 160))
    assert writer.isOpened()
    for i in range(3):
        writer.write(np.roll(frame, 4 * i, axis=1))
    writer.release()
    return path


def test_folder(image_folder, tmp_path):
    out = tmp_path / "out"
    assert main(["detect", str(image_folder), "--out", str(out)]) == 0
    header, rows = read_csv(out / "detections.csv")
    assert header == HEADER
    by_frame = {}
    for r in rows:
        by_frame.setdefault(int(r[0]), []).append(r[1])
        assert 0.35 <= float(r[2]) <= 1 and float(r[3]) <= float(r[5]) and float(r[4]) <= float(r[6])
    assert "person" in by_frame[0] and "cup" in by_frame[1]  # sorted order: a_astronaut, b_coffee
    assert sorted(p.name for p in (out / "annotated").iterdir()) == ["a_astronaut.png", "b_coffee.jpg"]
    ann = cv2.imread(str(out / "annotated" / "b_coffee.jpg"))
    assert ann.shape == (400, 600, 3)


def test_folder_with_class_filter_and_thresholds(image_folder, tmp_path):
    out = tmp_path / "out"
    assert main(["detect", str(image_folder), "--out", str(out), "--classes", "cup", "--conf", "0.3", "--iou", "0.4", "--no-annotate"]) == 0
    _, rows = read_csv(out / "detections.csv")
    assert rows and {r[1] for r in rows} == {"cup"} and {r[0] for r in rows} == {"1"}
    assert not (out / "annotated").exists()


def test_single_image(image_folder, tmp_path):
    out = tmp_path / "one"
    assert main(["detect", str(image_folder / "b_coffee.jpg"), "--out", str(out), "--classes", "cup"]) == 0
    _, rows = read_csv(out / "detections.csv")
    assert rows[0][:2] == ["0", "cup"]


def test_video(small_video, tmp_path):
    from hybridfocus.io import probe_video

    out = tmp_path / "vid"
    assert main(["detect", str(small_video), "--out", str(out), "--classes", "cup,bottle"]) == 0
    header, rows = read_csv(out / "detections.csv")
    assert header == HEADER
    assert {r[1] for r in rows} == {"cup"} and {int(r[0]) for r in rows} == {0, 1, 2}
    info = probe_video(out / "annotated.mp4")
    assert info["codec"] == "h264" and (info["width"], info["height"]) == (240, 160)
    cap = cv2.VideoCapture(str(out / "annotated.mp4"))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    assert n == 3


def test_interrupted_run_keeps_rows(small_video, tmp_path, monkeypatch):
    calls = {"n": 0}
    original = NanoDetDetector._detect

    def flaky(self, image):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(self, image)

    monkeypatch.setattr(NanoDetDetector, "_detect", flaky)
    out = tmp_path / "cut"
    assert main(["detect", str(small_video), "--out", str(out)]) == 130
    _, rows = read_csv(out / "detections.csv")
    assert {int(r[0]) for r in rows} == {0, 1}
    assert (out / "annotated.mp4").stat().st_size > 0


def test_bad_inputs(tmp_path, image_folder):
    out = str(tmp_path / "o")
    assert main(["detect", str(tmp_path / "missing.jpg"), "--out", out]) == 2
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["detect", str(empty), "--out", out]) == 2
    bad_video = tmp_path / "bad.mp4"
    bad_video.write_bytes(b"this is no video")
    assert main(["detect", str(bad_video), "--out", out]) == 2
    bad_image = tmp_path / "bad.jpg"
    bad_image.write_bytes(b"this is no image")
    assert main(["detect", str(bad_image), "--out", out]) == 2
    corrupt = tmp_path / "corrupt.onnx"
    corrupt.write_bytes(b"\x00" * 100)
    assert main(["detect", str(image_folder), "--out", out, "--model", str(corrupt)]) == 2
    assert main(["detect", str(image_folder), "--out", out, "--classes", "cupp"]) == 2
    assert main(["detect", str(image_folder), "--out", out, "--conf", "2"]) == 2


def test_bad_inputs_messages(tmp_path, caplog):
    bad_video = tmp_path / "bad.mp4"
    bad_video.write_bytes(b"this is no video")
    main(["detect", str(bad_video), "--out", str(tmp_path / "o")])
    assert "cannot read video" in caplog.text
    caplog.clear()
    main(["detect", str(tmp_path), "--out", str(tmp_path / "o"), "--classes", "cupp"])
    assert "holds no images" in caplog.text
