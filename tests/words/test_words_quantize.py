"""The Hamming quantiser equals a brute-force numpy oracle, ties included."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridfocus.words import HammingQuantizer, hamming_distances, load_default_vocabulary, pack_bits


def oracle_distances(desc: np.ndarray, words: np.ndarray) -> np.ndarray:
    return np.unpackbits(desc[:, None, :] ^ words[None, :, :], axis=2).sum(axis=2).astype(np.int32)


def oracle_nearest(desc: np.ndarray, words: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = oracle_distances(desc, words)
    return d.argmin(axis=1).astype(np.int32), d.min(axis=1)  # argmin: first (lowest) index on ties


@settings(max_examples=60, deadline=None)
@given(
    n_bytes=st.sampled_from([1, 3, 8, 16, 31, 32, 33, 40, 64]),
    n_words=st.integers(1, 70),
    n_desc=st.integers(0, 40),
    seed=st.integers(0, 2**32 - 1),
    sparse=st.booleans(),
)
def test_quantizer_matches_oracle(n_bytes, n_words, n_desc, seed, sparse):
    rng = np.random.default_rng(seed)
    if sparse:  # few distinct bit patterns: many exact ties between words
        words = (rng.integers(0, 2, (n_words, n_bytes)) * 255).astype(np.uint8)
        desc = (rng.integers(0, 2, (n_desc, n_bytes)) * 255).astype(np.uint8)
    else:
        words = rng.integers(0, 256, (n_words, n_bytes), dtype=np.uint8)
        desc = rng.integers(0, 256, (n_desc, n_bytes), dtype=np.uint8)
    q = HammingQuantizer(words)
    ids, dist = q.quantize(desc, return_distance=True)
    want_ids, want_dist = oracle_nearest(desc, words)
    np.testing.assert_array_equal(ids, want_ids)
    np.testing.assert_array_equal(dist, want_dist)
    assert ids.dtype == np.int32 and dist.dtype == np.int32
    np.testing.assert_array_equal(q.distances(desc), oracle_distances(desc, words))


def test_orb_descriptors_against_default_vocabulary(orb_descriptors):
    vocab = load_default_vocabulary()
    ids, dist = vocab.quantizer.quantize(orb_descriptors, return_distance=True)
    want_ids, want_dist = oracle_nearest(orb_descriptors, vocab.words)
    np.testing.assert_array_equal(ids, want_ids)
    np.testing.assert_array_equal(dist, want_dist)


def test_ties_go_to_lowest_index():
    words = np.array([[0b1111, 0], [0b0011, 0], [0b1100, 0], [0b0011, 0]], np.uint8)
    q = HammingQuantizer(words)
    # [0b0000, 0] is 2 bits from words 1, 2 and 3: the lowest index wins.
    ids, dist = q.quantize(np.array([[0, 0], [0b0011, 0]], np.uint8), return_distance=True)
    np.testing.assert_array_equal(ids, [1, 1])
    np.testing.assert_array_equal(dist, [2, 0])


def test_exact_words_map_to_themselves():
    rng = np.random.default_rng(1)
    words = rng.integers(0, 256, (500, 32), dtype=np.uint8)
    ids = HammingQuantizer(words).quantize(words)
    np.testing.assert_array_equal(ids, np.arange(500))


def test_extreme_distances():
    words = np.zeros((1, 32), np.uint8)
    ids, dist = HammingQuantizer(words).quantize(np.full((2, 32), 255, np.uint8), return_distance=True)
    np.testing.assert_array_equal(ids, [0, 0])
    np.testing.assert_array_equal(dist, [256, 256])


def test_pack_bits_pads_with_zeros():
    d = np.array([[1, 2, 3]], np.uint8)
    p = pack_bits(d)
    assert p.shape == (1, 1) and p.dtype == np.uint64
    assert p.view(np.uint8).tolist() == [[1, 2, 3, 0, 0, 0, 0, 0]]


def test_empty_descriptors():
    q = HammingQuantizer(np.zeros((3, 32), np.uint8))
    ids, dist = q.quantize(np.zeros((0, 32), np.uint8), return_distance=True)
    assert ids.shape == (0,) and dist.shape == (0,)


def test_hamming_distances_helper():
    a = np.array([[0], [255]], np.uint8)
    b = np.array([[1], [3], [255]], np.uint8)
    np.testing.assert_array_equal(hamming_distances(a, b), [[1, 2, 8], [7, 6, 0]])


def test_errors_are_clear():
    q = HammingQuantizer(np.zeros((3, 32), np.uint8))
    with pytest.raises(ValueError, match="32 bytes per row"):
        q.quantize(np.zeros((2, 16), np.uint8))
    with pytest.raises(ValueError, match="2-D"):
        q.quantize(np.zeros(32, np.uint8))
    with pytest.raises(TypeError, match="integers"):
        q.quantize(np.full((2, 32), 0.5))
    with pytest.raises(ValueError, match="at least one vocabulary word"):
        HammingQuantizer(np.zeros((0, 32), np.uint8))
    with pytest.raises(ValueError, match="pack_bits"):
        q.quantize_packed(np.zeros((2, 3), np.uint64))
