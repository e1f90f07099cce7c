"""Exact nearest-word search for binary descriptors by Hamming distance (L1, numpy + numba).

A vocabulary of ``V`` binary words of ``B`` bytes is packed into 64-bit lanes and stored
transposed, shape ``(L, V)`` with ``L = ceil(B / 8)``, so that the inner loop over the
vocabulary reads contiguous memory and LLVM vectorises the popcount (AVX-512 ``vpopcntq``
where available, otherwise SWAR on SIMD registers). Each descriptor gets the index of the
word at the smallest Hamming distance; ties go to the lowest index, exactly as a brute-force
``argmin`` would.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._validation import as_array

__all__ = ["HammingQuantizer", "pack_bits", "hamming_distances"]

_M1 = np.uint64(0x5555555555555555)
_M2 = np.uint64(0x3333333333333333)
_M4 = np.uint64(0x0F0F0F0F0F0F0F0F)
_H01 = np.uint64(0x0101010101010101)
_S1 = np.uint64(1)
_S2 = np.uint64(2)
_S4 = np.uint64(4)
_S56 = np.uint64(56)


@njit(cache=True, inline="always")
def _popcount64(x):  # pragma: no cover - compiled
    """SWAR popcount of a uint64; LLVM turns this idiom into a (vector) popcount instruction."""
    x = x - ((x >> _S1) & _M1)
    x = (x & _M2) + ((x >> _S2) & _M2)
    x = (x + (x >> _S4)) & _M4
    return (x * _H01) >> _S56


@njit(cache=True)
def _distances_to_all(desc, i, words_t, dist):  # pragma: no cover - compiled
    """Fill ``dist[j]`` (uint16) with the Hamming distance of ``desc[i]`` to word ``j``."""
    n_lanes = words_t.shape[0]
    n_words = words_t.shape[1]
    for j in range(n_words):
        dist[j] = 0
    k = 0
    while k + 4 <= n_lanes:
        d0 = desc[i, k]
        d1 = desc[i, k + 1]
        d2 = desc[i, k + 2]
        d3 = desc[i, k + 3]
        for j in range(n_words):
            dist[j] += np.uint16(
                _popcount64(d0 ^ words_t[k, j])
                + _popcount64(d1 ^ words_t[k + 1, j])
                + _popcount64(d2 ^ words_t[k + 2, j])
                + _popcount64(d3 ^ words_t[k + 3, j])
            )
        k += 4
    while k < n_lanes:
        d0 = desc[i, k]
        for j in range(n_words):
            dist[j] += np.uint16(_popcount64(d0 ^ words_t[k, j]))
        k += 1


_KEY_SHIFT = np.uint64(32)
_KEY_MASK = np.uint64(0xFFFFFFFF)
_KEY_MAX = np.uint64(0xFFFFFFFFFFFFFFFF)


@njit(cache=True)
def _nearest4_kernel(desc, words_t, out_ids, out_dist):  # pragma: no cover - compiled
    """Nearest word for 4-lane (256-bit, ORB) descriptors; see :func:`_nearest_kernel`.

    The running minimum of the key ``distance << 32 | index`` gives the smallest distance and,
    among equal distances, the lowest index, in one vectorisable pass without a second
    search for the index. Two descriptors share each pass over the vocabulary.
    """
    n = desc.shape[0]
    n_words = words_t.shape[1]
    for i in range(0, n, 2):
        k = min(i + 1, n - 1)  # odd n: the last descriptor is simply done twice
        a0 = desc[i, 0]
        a1 = desc[i, 1]
        a2 = desc[i, 2]
        a3 = desc[i, 3]
        b0 = desc[k, 0]
        b1 = desc[k, 1]
        b2 = desc[k, 2]
        b3 = desc[k, 3]
        best_a = _KEY_MAX
        best_b = _KEY_MAX
        for j in range(n_words):
            w0 = words_t[0, j]
            w1 = words_t[1, j]
            w2 = words_t[2, j]
            w3 = words_t[3, j]
            jj = np.uint64(j)
            da = _popcount64(a0 ^ w0) + _popcount64(a1 ^ w1) + _popcount64(a2 ^ w2) + _popcount64(a3 ^ w3)
            db = _popcount64(b0 ^ w0) + _popcount64(b1 ^ w1) + _popcount64(b2 ^ w2) + _popcount64(b3 ^ w3)
            best_a = min(best_a, (da << _KEY_SHIFT) | jj)
            best_b = min(best_b, (db << _KEY_SHIFT) | jj)
        out_ids[i] = best_a & _KEY_MASK
        out_dist[i] = best_a >> _KEY_SHIFT
        out_ids[k] = best_b & _KEY_MASK
        out_dist[k] = best_b >> _KEY_SHIFT


@njit(cache=True)
def _nearest_any_kernel(desc, words_t, out_ids, out_dist):  # pragma: no cover - compiled
    """Nearest word for descriptors of any lane count; see :func:`_nearest_kernel`."""
    n = desc.shape[0]
    n_words = words_t.shape[1]
    dist = np.empty(n_words, np.uint16)
    for i in range(n):
        _distances_to_all(desc, i, words_t, dist)
        best = _KEY_MAX
        for j in range(n_words):
            best = min(best, (np.uint64(dist[j]) << _KEY_SHIFT) | np.uint64(j))
        out_ids[i] = best & _KEY_MASK
        out_dist[i] = best >> _KEY_SHIFT


@njit(cache=True)
def _nearest_kernel(desc, words_t, out_ids, out_dist):  # pragma: no cover - compiled
    """Nearest word (lowest index on ties) and its distance for every row of ``desc``.

    desc : uint64 (n, L); words_t : uint64 (L, V) with V < 2**32; out_ids : int32 (n,);
    out_dist : int32 (n,).
    """
    if words_t.shape[0] == 4:
        _nearest4_kernel(desc, words_t, out_ids, out_dist)
    else:
        _nearest_any_kernel(desc, words_t, out_ids, out_dist)


@njit(cache=True)
def _pairwise_kernel(desc, words_t, out):  # pragma: no cover - compiled
    """Full distance matrix, out : int32 (n, V)."""
    n = desc.shape[0]
    n_words = words_t.shape[1]
    dist = np.empty(n_words, np.uint16)
    for i in range(n):
        _distances_to_all(desc, i, words_t, dist)
        for j in range(n_words):
            out[i, j] = dist[j]


def pack_bits(descriptors: np.ndarray, *, name: str = "descriptors") -> np.ndarray:
    """Pack binary descriptors into 64-bit lanes.

    Parameters
    ----------
    descriptors : ndarray, shape (n, B), uint8
        One binary descriptor of ``B`` bytes per row (ORB: B = 32).
    name : str
        Name used in error messages.

    Returns
    -------
    ndarray, shape (n, ceil(B / 8)), uint64
        The same bits, zero-padded to a whole number of lanes (padding adds no distance).
    """
    d = as_array(name, descriptors, dtype=np.uint8, ndim=2)
    n, n_bytes = d.shape
    if n_bytes == 0:
        raise ValueError(f"{name} must have at least one byte per descriptor, got shape {d.shape}")
    n_lanes = -(-n_bytes // 8)
    if n_bytes != 8 * n_lanes:
        padded = np.zeros((n, 8 * n_lanes), np.uint8)
        padded[:, :n_bytes] = d
        d = padded
    return np.ascontiguousarray(d).view(np.uint64).reshape(n, n_lanes)


class HammingQuantizer:
    """Map binary descriptors to the nearest word of a fixed binary vocabulary.

    Parameters
    ----------
    words : ndarray, shape (V, B), uint8
        The vocabulary: ``V`` binary words of ``B`` bytes (``V`` < 2**31, ``B`` <= 1024).

    Attributes
    ----------
    size : int
        Number of words ``V``.
    descriptor_bytes : int
        Bytes per descriptor ``B``.
    words_t : ndarray, shape (ceil(B / 8), V), uint64
        The packed, transposed vocabulary the kernel scans (read-only).

    Examples
    --------
    >>> q = HammingQuantizer(np.array([[0, 0], [255, 255]], np.uint8))
    >>> q.quantize(np.array([[1, 0], [254, 255]], np.uint8))
    array([0, 1], dtype=int32)
    """

    def __init__(self, words: np.ndarray) -> None:
        w = as_array("words", words, dtype=np.uint8, ndim=2)
        if w.shape[0] == 0:
            raise ValueError("words must hold at least one vocabulary word, got shape (0, B)")
        if w.shape[1] > 1024:
            raise ValueError(f"descriptors longer than 1024 bytes are not supported, got {w.shape[1]}")
        self.size = int(w.shape[0])
        self.descriptor_bytes = int(w.shape[1])
        words_t = np.ascontiguousarray(pack_bits(w, name="words").T)
        words_t.setflags(write=False)
        self.words_t = words_t

    def __repr__(self) -> str:
        return f"HammingQuantizer(size={self.size}, descriptor_bytes={self.descriptor_bytes})"

    def _pack(self, descriptors: np.ndarray) -> np.ndarray:
        d = as_array("descriptors", descriptors, dtype=np.uint8, ndim=2)
        if d.shape[1] != self.descriptor_bytes:
            raise ValueError(
                f"descriptors must have {self.descriptor_bytes} bytes per row to match the vocabulary, "
                f"got shape {d.shape}"
            )
        return pack_bits(d)

    def quantize_packed(self, packed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest word for descriptors already packed by :func:`pack_bits` (no copying).

        Parameters
        ----------
        packed : ndarray, shape (n, ceil(B / 8)), uint64, C-contiguous

        Returns
        -------
        ids : ndarray, shape (n,), int32
        distances : ndarray, shape (n,), int32
        """
        if (
            not isinstance(packed, np.ndarray)
            or packed.dtype != np.uint64
            or packed.ndim != 2
            or packed.shape[1] != self.words_t.shape[0]
        ):
            raise ValueError(
                f"packed must be a uint64 array of shape (n, {self.words_t.shape[0]}) from pack_bits, "
                f"got {getattr(packed, 'shape', None)} {getattr(packed, 'dtype', type(packed).__name__)}"
            )
        packed = np.ascontiguousarray(packed)
        n = packed.shape[0]
        ids = np.empty(n, np.int32)
        dist = np.empty(n, np.int32)
        if n:
            _nearest_kernel(packed, self.words_t, ids, dist)
        return ids, dist

    def quantize(self, descriptors: np.ndarray, *, return_distance: bool = False):
        """Index of the nearest vocabulary word for every descriptor.

        Parameters
        ----------
        descriptors : ndarray, shape (n, B), uint8
        return_distance : bool
            Also return the Hamming distance to that word.

        Returns
        -------
        ids : ndarray, shape (n,), int32
            Nearest word per descriptor, lowest index on ties.
        distances : ndarray, shape (n,), int32
            Only with ``return_distance=True``.
        """
        ids, dist = self.quantize_packed(self._pack(descriptors))
        return (ids, dist) if return_distance else ids

    def distances(self, descriptors: np.ndarray) -> np.ndarray:
        """All Hamming distances, shape (n, V), int32 (for tests and diagnostics)."""
        packed = self._pack(descriptors)
        out = np.empty((packed.shape[0], self.size), np.int32)
        if packed.shape[0]:
            _pairwise_kernel(packed, self.words_t, out)
        return out


def hamming_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamming distance matrix between two sets of binary descriptors.

    Parameters
    ----------
    a : ndarray, shape (n, B), uint8
    b : ndarray, shape (m, B), uint8

    Returns
    -------
    ndarray, shape (n, m), int32
    """
    return HammingQuantizer(b).distances(a)
