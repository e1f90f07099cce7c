"""k-majority training: recovers planted words, is deterministic, explains its failures."""

from __future__ import annotations

import numpy as np
import pytest

from hybridfocus.words import Vocabulary, hamming_distances, train_kmajority, train_vocabulary


def planted(n_words=12, n=1200, flip=0.06, seed=0):
    rng = np.random.default_rng(seed)
    centres = rng.integers(0, 256, (n_words, 32), dtype=np.uint8)
    labels = rng.integers(0, n_words, n)
    bits = np.unpackbits(centres[labels], axis=1)
    noise = rng.random(bits.shape) < flip
    return centres, np.packbits(bits ^ noise, axis=1)


def test_recovers_planted_words():
    centres, desc = planted()
    progress = []
    words, info = train_kmajority(desc, 12, random_state=3, callback=progress.append)
    assert words.shape == (12, 32) and words.dtype == np.uint8
    # every planted centre has a learned word within a few bits (majority removes the noise)
    d = hamming_distances(centres, words)
    assert np.sort(d.min(axis=1))[-2] <= 3  # allow one seeding miss at most
    assert info["n_descriptors"] == 1200 and info["iterations"] == len(progress)
    assert progress[0]["changed"] == 1200 and progress[0]["iteration"] == 1
    assert set(progress[0]) == {"iteration", "max_iter", "changed", "mean_distance", "empty"}
    if info["converged"]:
        assert progress[-1]["changed"] == 0
    # the mean distance does not grow from the first pass
    assert progress[-1]["mean_distance"] <= progress[0]["mean_distance"]


def test_deterministic():
    _, desc = planted(seed=1)
    a, ia = train_kmajority(desc, 20, random_state=7)
    b, ib = train_kmajority(desc, 20, random_state=7)
    np.testing.assert_array_equal(a, b)
    assert ia == ib
    c, _ = train_kmajority(desc, 20, random_state=8)
    assert not np.array_equal(a, c)


def test_words_are_majorities_of_their_members():
    _, desc = planted(n_words=5, n=400, seed=2)
    words, info = train_kmajority(desc, 5, max_iter=100, random_state=0)
    assert info["converged"]
    labels = hamming_distances(desc, words).argmin(axis=1)
    for k in range(5):
        members = np.unpackbits(desc[labels == k], axis=1)
        frac = members.mean(axis=0)
        word_bits = np.unpackbits(words[k])
        assert ((frac > 0.5) <= (word_bits == 1)).all()  # strict majorities are set
        assert ((frac < 0.5) <= (word_bits == 0)).all()  # strict minorities are clear


def test_size_equal_to_distinct_count():
    rng = np.random.default_rng(0)
    base = rng.integers(0, 256, (6, 32), dtype=np.uint8)
    desc = np.repeat(base, 5, axis=0)
    words, _ = train_kmajority(desc, 6)
    assert np.unique(words, axis=0).shape[0] == 6


def test_errors():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="at least size=10 training descriptors, got 5"):
        train_kmajority(rng.integers(0, 256, (5, 32), dtype=np.uint8), 10)
    same = np.zeros((50, 32), np.uint8)
    same[:3, 0] = [1, 2, 3]
    with pytest.raises(ValueError, match="only 4 distinct values"):
        train_kmajority(same, 10)
    with pytest.raises(ValueError, match="size"):
        train_kmajority(same, 0)
    with pytest.raises(ValueError, match="32 bytes each"):
        train_vocabulary(np.zeros((50, 16), np.uint8), 5)


def test_train_vocabulary_records_details():
    _, desc = planted(seed=4)
    v = train_vocabulary(desc, 12, training_inputs=["x.png"], metadata={"detector": {"n_keypoints": 5}},
                         random_state=np.int64(2), max_iter=4)
    assert isinstance(v, Vocabulary) and v.size == 12 and v.descriptor_type == "orb"
    assert v.training_inputs == ("x.png",)
    t = v.metadata["training"]
    assert t["method"] == "k-majority" and t["random_state"] == 2 and t["max_iter"] == 4
    assert v.metadata["detector"] == {"n_keypoints": 5}
    g = train_vocabulary(desc, 12, random_state=np.random.default_rng(0), max_iter=2)
    assert g.metadata["training"]["random_state"] == "generator"
