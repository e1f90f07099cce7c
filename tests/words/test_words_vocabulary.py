"""Vocabulary files: round trip, atomic writes, clear errors for corrupt or mismatched files."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from hybridfocus.topics import SpatioTemporalTopicModel
from hybridfocus.words import (
    FORMAT_VERSION,
    Vocabulary,
    as_vocabulary,
    default_vocabulary_path,
    load_default_vocabulary,
)


@pytest.fixture()
def vocab() -> Vocabulary:
    rng = np.random.default_rng(0)
    return Vocabulary(
        rng.integers(0, 256, (50, 32), dtype=np.uint8),
        "orb",
        ("a.png", "folder/", "clip.mp4"),
        {"detector": {"n_keypoints": 1000}, "note": "test"},
    )


def _valid_arrays(vocab: Vocabulary) -> dict[str, np.ndarray]:
    return {
        "format": np.array("hybridfocus-vocabulary"),
        "format_version": np.array(FORMAT_VERSION),
        "descriptor_type": np.array(vocab.descriptor_type),
        "size": np.array(vocab.size),
        "words": vocab.words,
        "training_inputs": np.array(vocab.training_inputs),
        "metadata_json": np.array(json.dumps(dict(vocab.metadata))),
    }


def test_round_trip(tmp_path, vocab):
    path = vocab.save(tmp_path / "v.npz")
    loaded = Vocabulary.load(path)
    np.testing.assert_array_equal(loaded.words, vocab.words)
    assert loaded.descriptor_type == "orb"
    assert loaded.size == 50 and len(loaded) == 50 and loaded.descriptor_bytes == 32
    assert loaded.training_inputs == ("a.png", "folder/", "clip.mp4")
    assert loaded.metadata == {"detector": {"n_keypoints": 1000}, "note": "test"}
    with np.load(path) as npz:  # loads without pickle
        assert int(npz["format_version"]) == FORMAT_VERSION
        assert int(npz["size"]) == 50


def test_save_is_atomic_and_overwrites(tmp_path, vocab):
    path = tmp_path / "v.npz"
    path.write_bytes(b"old")
    vocab.save(path)
    assert sorted(os.listdir(tmp_path)) == ["v.npz"]  # no temporary file left behind
    assert Vocabulary.load(path).size == 50


def test_save_keeps_the_data_under_a_name_without_npz(tmp_path, vocab):
    vocab.save(tmp_path / "v.voc")
    assert sorted(os.listdir(tmp_path)) == ["v.voc"]
    np.testing.assert_array_equal(Vocabulary.load(tmp_path / "v.voc").words, vocab.words)


def test_a_file_that_is_no_archive_or_a_folder_is_named_without_numpy_s_unpickling_advice(tmp_path):
    video = tmp_path / "clip.avi"
    video.write_bytes(b"RIFF" + bytes(range(200)) * 20)
    for load in (Vocabulary.load, SpatioTemporalTopicModel.load):
        with pytest.raises(ValueError, match="not a NumPy .npz archive") as e:
            load(video)
        assert "allow_pickle" not in str(e.value)
        with pytest.raises(ValueError, match="is a folder"):
            load(tmp_path)


def test_save_into_missing_folder(tmp_path, vocab):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        vocab.save(tmp_path / "nope" / "v.npz")


def test_empty_training_inputs_round_trip(tmp_path):
    v = Vocabulary(np.zeros((2, 32), np.uint8))
    assert Vocabulary.load(v.save(tmp_path / "v.npz")).training_inputs == ()


def test_words_are_read_only(vocab):
    with pytest.raises(ValueError):
        vocab.words[0, 0] = 1


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        Vocabulary.load(tmp_path / "missing.npz")


def test_not_an_npz(tmp_path):
    bad = tmp_path / "v.npz"
    bad.write_text("this is not an archive\n")
    with pytest.raises(ValueError, match="not a readable .npz"):
        Vocabulary.load(bad)


def test_single_npy_array(tmp_path):
    bad = tmp_path / "v.npy"
    np.save(bad, np.zeros((5, 32), np.uint8))
    with pytest.raises(ValueError, match="single array"):
        Vocabulary.load(bad)


def test_truncated_archive(tmp_path, vocab):
    path = vocab.save(tmp_path / "v.npz")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=str(path.name)):
        Vocabulary.load(path)


def test_corrupted_member(tmp_path, vocab):
    path = tmp_path / "v.npz"
    np.savez(path, **_valid_arrays(vocab))  # uncompressed: words stored verbatim
    data = bytearray(path.read_bytes())
    i = data.find(vocab.words.tobytes()[:16])
    assert i > 0
    data[i : i + 16] = bytes(16 - b for b in range(16))
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="corrupt"):
        Vocabulary.load(path)


def test_missing_keys(tmp_path, vocab):
    path = tmp_path / "v.npz"
    arrays = _valid_arrays(vocab)
    del arrays["descriptor_type"], arrays["size"]
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=r"missing key\(s\) \['descriptor_type', 'size'\]"):
        Vocabulary.load(path)


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("format_version", np.array(FORMAT_VERSION + 1), "format version 2"),
        ("format", np.array("something-else"), "format is"),
        ("words", np.zeros((50, 16), np.uint8), "32 bytes each"),
        ("words", np.zeros((50, 32), np.float32), "uint8"),
        ("words", np.zeros(50, np.uint8), "shape"),
        ("size", np.array(49), "size says 49"),
        ("size", np.array("50"), "integer scalar"),
        ("metadata_json", np.array("{not json"), "not valid JSON"),
        ("metadata_json", np.array("[1, 2]"), "JSON object"),
        ("training_inputs", np.zeros((2, 2)), "1-D string array"),
    ],
)
def test_inconsistent_contents(tmp_path, vocab, key, value, match):
    path = tmp_path / "v.npz"
    arrays = _valid_arrays(vocab)
    arrays[key] = value
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=match) as info:
        Vocabulary.load(path)
    assert str(path) in str(info.value)


def test_constructor_validation():
    with pytest.raises(ValueError, match="32 bytes each"):
        Vocabulary(np.zeros((3, 8), np.uint8), "orb")
    assert Vocabulary(np.zeros((3, 8), np.uint8), "brief64").descriptor_bytes == 8
    with pytest.raises(ValueError, match="V >= 1"):
        Vocabulary(np.zeros((0, 32), np.uint8))
    with pytest.raises(TypeError, match="JSON"):
        Vocabulary(np.zeros((1, 32), np.uint8), metadata={"x": object()})
    with pytest.raises(TypeError, match="sequence of strings"):
        Vocabulary(np.zeros((1, 32), np.uint8), training_inputs="a.png")


def test_default_vocabulary():
    path = default_vocabulary_path()
    assert path.is_file() and path.stat().st_size < 2_000_000
    v = load_default_vocabulary()
    assert v.size == 5000 and v.descriptor_type == "orb" and v.descriptor_bytes == 32
    assert len(v.training_inputs) > 0
    assert v.metadata["training"]["method"] == "k-majority"
    # every word distinct, so no id is unreachable
    assert np.unique(v.words, axis=0).shape[0] == 5000
    assert load_default_vocabulary() is v  # cached


def test_as_vocabulary(tmp_path, vocab):
    assert as_vocabulary(vocab) is vocab
    assert as_vocabulary(None) is load_default_vocabulary()
    path = vocab.save(tmp_path / "v.npz")
    assert as_vocabulary(str(path)).size == 50
    assert as_vocabulary(path).size == 50
    with pytest.raises(TypeError, match="Vocabulary, a path"):
        as_vocabulary(42)
