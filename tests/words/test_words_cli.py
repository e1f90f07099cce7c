"""``hybridfocus vocab train`` and ``vocab info`` end to end on small inputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hybridfocus.cli import main
from hybridfocus.words import OrbWordExtractor, Vocabulary

import cv2


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, frame_640, coffee_bgr):
    root = tmp_path_factory.mktemp("vocab_inputs")
    folder = root / "photos"
    (folder / "sub").mkdir(parents=True)
    cv2.imwrite(str(folder / "a.png"), frame_640[:240, :320])
    cv2.imwrite(str(folder / "sub" / "b.jpg"), coffee_bgr)
    (folder / "notes.txt").write_text("ignored: not an image")
    single = root / "c.png"
    cv2.imwrite(str(single), frame_640[240:, 320:])
    video = root / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (320, 240))
    assert writer.isOpened()
    for i in range(9):
        writer.write(np.ascontiguousarray(np.roll(frame_640, 7 * i, axis=1)[:240, :320]))
    writer.release()
    return {"folder": folder, "single": single, "video": video, "root": root}


def test_train_and_info(inputs, tmp_path, capsys):
    out = tmp_path / "v.npz"
    args = [
        "vocab", "train", str(inputs["folder"]), str(inputs["single"]), str(inputs["video"]),
        "--size", "64", "--keypoints", "300", "--frame-step", "4", "--iterations", "5",
        "--scales", "1,0.8", "--out", str(out),
    ]
    assert main(args) == 0
    v = Vocabulary.load(out)
    assert v.size == 64 and v.descriptor_type == "orb"
    assert v.training_inputs == (str(inputs["folder"]), str(inputs["single"]), str(inputs["video"]))
    meta = v.metadata
    assert meta["n_frames"] == 2 + 1 + 3  # two photos in the folder, one image, frames 0, 4, 8
    assert meta["detector"]["n_keypoints"] == 300 and meta["scales"] == [1.0, 0.8]
    assert meta["training"]["iterations"] <= 5 and meta["opencv_version"] == cv2.__version__
    # deterministic: the same command gives the same words
    out2 = tmp_path / "v2.npz"
    assert main(args[:-1] + [str(out2), "--no-progress"]) == 0
    np.testing.assert_array_equal(Vocabulary.load(out2).words, v.words)
    # the trained vocabulary works in an extractor
    obs = OrbWordExtractor(out).extract(cv2.imread(str(inputs["single"])), 0)
    assert obs.vocabulary_size == 64 and len(obs) > 0
    capsys.readouterr()
    assert main(["vocab", "info", str(out)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["size"] == 64 and info["descriptor_type"] == "orb" and info["descriptor_bytes"] == 32


def test_train_max_descriptors_and_preprocessing(inputs, tmp_path):
    out = tmp_path / "v.npz"
    rc = main([
        "vocab", "train", str(inputs["single"]), "--size", "20", "--keypoints", "200", "--max-descriptors",
        "50", "--clahe", "--max-width", "200", "--no-progress", "--out", str(out),
    ])
    assert rc == 0
    meta = Vocabulary.load(out).metadata
    assert meta["training"]["n_descriptors"] == 50
    assert meta["preprocessor"] == {"max_width_px": 200, "clahe": True}


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--size", "0"], "--size must be >= 1"),
        (["--size", "100000"], "descriptors for --size 100000; add inputs, raise --keypoints"),
        (["--size", "10", "--max-descriptors", "5"], "only 5 descriptors for --size 10; raise --max-descriptors (now 5;"),
        (["--scales", "1,x"], "--scales must be comma-separated numbers"),
        (["--seed", "-1"], "--seed must be >= 0"),
    ],
)
def test_train_user_errors(inputs, tmp_path, caplog, extra, message):
    out = tmp_path / "v.npz"
    args = ["vocab", "train", str(inputs["single"]), "--no-progress", "--keypoints", "100", "--out", str(out)]
    assert main(args + extra) == 2
    assert message in caplog.text
    assert not out.exists()


def test_train_bad_paths(inputs, tmp_path, caplog):
    single = str(inputs["single"])
    assert main(["vocab", "train", str(tmp_path / "missing.png"), "--out", str(tmp_path / "v.npz")]) == 2
    assert "missing.png does not exist" in caplog.text
    assert main(["vocab", "train", single, "--out", str(tmp_path / "v.txt")]) == 2
    assert "must name an .npz file" in caplog.text
    assert main(["vocab", "train", single, "--out", str(tmp_path / "no" / "v.npz")]) == 2
    assert "output folder" in caplog.text


def test_train_unreadable_inputs(tmp_path, caplog):
    bad = tmp_path / "bad.png"
    bad.write_text("not a png")
    assert main(["vocab", "train", str(bad), "--no-progress", "--out", str(tmp_path / "v.npz")]) == 2
    assert "cannot read image" in caplog.text
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["vocab", "train", str(empty), "--no-progress", "--out", str(tmp_path / "v.npz")]) == 2
    assert "holds no images or videos" in caplog.text


def test_info_on_corrupt_file(tmp_path, caplog):
    bad = tmp_path / "v.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    assert main(["vocab", "info", str(bad)]) == 2
    assert "v.npz" in caplog.text


def test_vocab_without_action(capsys):
    assert main(["vocab"]) == 2
    assert "train" in capsys.readouterr().out
