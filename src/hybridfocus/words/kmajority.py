"""Vocabulary training: k-majority clustering of binary descriptors (L1, numpy + numba).

k-majority is k-means for bit strings under the Hamming distance (Grana et al., 2013): each
descriptor is assigned to its nearest centre (exact, :mod:`hybridfocus.words.quantize`), and
each centre becomes the bitwise majority vote of its members. Centres start from a k-means++
seeding (probability proportional to the squared distance to the nearest chosen centre).
Clusters that run empty are re-seeded with the descriptors farthest from their centres.
A fixed ``random_state`` gives identical vocabularies.
"""

from __future__ import annotations

import logging
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numba import njit

from .._rng import check_random_state
from .._validation import as_array, check_int
from .quantize import _distances_to_all, _nearest_kernel, pack_bits
from .vocabulary import DESCRIPTOR_BYTES, Vocabulary

__all__ = ["train_kmajority", "train_vocabulary", "KMajorityProgress"]

logger = logging.getLogger(__name__)

#: ``callback(progress)`` receives one of these after every assignment pass.
KMajorityProgress = Mapping[str, Any]


@njit(cache=True)
def _kmeanspp_kernel(desc, desc_t, first, uniforms, out_index):  # pragma: no cover - compiled
    """k-means++ seeding under the Hamming distance.

    desc : uint64 (N, L); desc_t : uint64 (L, N); first : index of the first centre;
    uniforms : float64 (K,) in [0, 1); out_index : int64 (K,) chosen descriptor indices.
    Returns the number of centres chosen (< K when fewer distinct descriptors exist).
    """
    n = desc.shape[0]
    k_total = out_index.shape[0]
    dist = np.empty(n, np.uint16)
    weight = np.empty(n, np.int64)
    for i in range(n):
        weight[i] = np.int64(1) << 62
    chosen = first
    for c in range(k_total):
        out_index[c] = chosen
        if c + 1 == k_total:
            return k_total
        _distances_to_all(desc, chosen, desc_t, dist)
        total = np.int64(0)
        for i in range(n):
            d = np.int64(dist[i])
            w = d * d
            if w < weight[i]:
                weight[i] = w
            total += weight[i]
        if total == 0:
            return c + 1
        target = np.int64(uniforms[c + 1] * total)
        if target >= total:
            target = total - 1
        acc = np.int64(0)
        chosen = n - 1
        for i in range(n):
            acc += weight[i]
            if acc > target:
                chosen = i
                break
    return k_total


@njit(cache=True)
def _majority_kernel(desc, labels, old, new, counts, sizes):  # pragma: no cover - compiled
    """Bitwise majority of each cluster's members; ties and empty clusters keep the old bit.

    desc : uint64 (N, L); labels : int32 (N,); old, new : uint64 (K, L);
    counts : int32 (K, 64 L) scratch; sizes : int64 (K,) output member counts.
    """
    n, n_lanes = desc.shape
    n_centres = old.shape[0]
    counts[:, :] = 0
    sizes[:] = 0
    one = np.uint64(1)
    for i in range(n):
        c = labels[i]
        sizes[c] += 1
        for k in range(n_lanes):
            x = desc[i, k]
            base = 64 * k
            for b in range(64):
                counts[c, base + b] += np.int32((x >> np.uint64(b)) & one)
    for c in range(n_centres):
        s = sizes[c]
        for k in range(n_lanes):
            word = np.uint64(0)
            base = 64 * k
            for b in range(64):
                twice = 2 * np.int64(counts[c, base + b])
                bit = one << np.uint64(b)
                if twice > s or (twice == s and (old[c, k] & bit) != 0):
                    word |= bit
            new[c, k] = word


def train_kmajority(
    descriptors: np.ndarray,
    size: int,
    *,
    max_iter: int = 30,
    random_state: Any = 0,
    callback: Callable[[KMajorityProgress], None] | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Cluster binary descriptors into ``size`` words by k-majority.

    Parameters
    ----------
    descriptors : ndarray, shape (N, B), uint8
        Training descriptors, N >= size.
    size : int
        Number of words K.
    max_iter : int
        Maximum number of assignment/update rounds.
    random_state : None, int or numpy.random.Generator
        Seed of the k-means++ seeding.
    callback : callable, optional
        Called after every assignment pass with a mapping with keys ``iteration``, ``max_iter``,
        ``changed`` (descriptors that changed word), ``mean_distance`` and ``empty`` (clusters
        re-seeded).

    Returns
    -------
    words : ndarray, shape (size, B), uint8
    info : dict
        ``iterations``, ``converged``, ``mean_distance``, ``n_descriptors``, ``reseeded``.

    Raises
    ------
    ValueError
        If there are fewer distinct descriptors than ``size``.
    """
    d = as_array("descriptors", descriptors, dtype=np.uint8, ndim=2)
    k = check_int("size", size, minimum=1)
    max_iter = check_int("max_iter", max_iter, minimum=1)
    n, n_bytes = d.shape
    if n < k:
        raise ValueError(
            f"need at least size={k} training descriptors, got {n}; use a smaller --size or more inputs"
        )
    rng = check_random_state(random_state)
    packed = pack_bits(d)
    packed_t = np.ascontiguousarray(packed.T)
    first = int(rng.integers(n))
    uniforms = rng.random(k)
    index = np.empty(k, np.int64)
    n_chosen = int(_kmeanspp_kernel(packed, packed_t, first, uniforms, index))
    if n_chosen < k:
        raise ValueError(
            f"the training descriptors hold only {n_chosen} distinct values, fewer than size={k}; "
            "use a smaller --size or more varied inputs"
        )
    centres = packed[index].copy()
    new = np.empty_like(centres)
    counts = np.empty((k, 64 * packed.shape[1]), np.int32)
    sizes = np.empty(k, np.int64)
    labels = np.full(n, -1, np.int32)
    new_labels = np.empty(n, np.int32)
    dist = np.empty(n, np.int32)
    converged = False
    reseeded = 0
    iterations = 0
    for it in range(1, max_iter + 1):
        iterations = it
        _nearest_kernel(packed, np.ascontiguousarray(centres.T), new_labels, dist)
        changed = int(np.count_nonzero(new_labels != labels))
        labels, new_labels = new_labels, labels
        mean_distance = float(dist.mean())
        if changed == 0:
            converged = True
            empty = 0
        else:
            _majority_kernel(packed, labels, centres, new, counts, sizes)
            centres, new = new, centres
            empty_ids = np.flatnonzero(sizes == 0)
            empty = int(empty_ids.size)
            if empty:
                far = np.argsort(-dist, kind="stable")[:empty]
                centres[empty_ids] = packed[far]
                reseeded += empty
        logger.debug("k-majority iteration %d: %d changed, mean distance %.2f", it, changed, mean_distance)
        if callback is not None:
            callback(
                {
                    "iteration": it,
                    "max_iter": max_iter,
                    "changed": changed,
                    "mean_distance": mean_distance,
                    "empty": empty,
                }
            )
        if converged:
            break
    words = np.ascontiguousarray(centres).view(np.uint8).reshape(k, -1)[:, :n_bytes].copy()
    info = {
        "iterations": iterations,
        "converged": converged,
        "mean_distance": mean_distance,
        "n_descriptors": n,
        "reseeded": reseeded,
    }
    return words, info


def train_vocabulary(
    descriptors: np.ndarray,
    size: int,
    *,
    descriptor_type: str = "orb",
    training_inputs: Sequence[str] = (),
    metadata: Mapping[str, Any] | None = None,
    max_iter: int = 30,
    random_state: Any = 0,
    callback: Callable[[KMajorityProgress], None] | None = None,
) -> Vocabulary:
    """Train a :class:`~hybridfocus.words.Vocabulary` by k-majority clustering.

    Parameters
    ----------
    descriptors : ndarray, shape (N, B), uint8
        Training descriptors (ORB: B = 32).
    size : int
        Number of words.
    descriptor_type : str
        Recorded in the vocabulary; extractors check it.
    training_inputs : sequence of str
        Where the descriptors came from (recorded in the file).
    metadata : mapping, optional
        Extra JSON-serialisable details to record; the training details are added under
        ``"training"``.
    max_iter, random_state, callback
        See :func:`train_kmajority`.
    """
    d = as_array("descriptors", descriptors, dtype=np.uint8, ndim=2)
    want = DESCRIPTOR_BYTES.get(descriptor_type)
    if want is not None and d.shape[1] != want:
        raise ValueError(f"{descriptor_type} descriptors must have {want} bytes each, got shape {d.shape}")
    words, info = train_kmajority(d, size, max_iter=max_iter, random_state=random_state, callback=callback)
    meta = dict(metadata or {})
    if random_state is None or isinstance(random_state, (int, np.integer)):
        seed: int | str | None = None if random_state is None else int(random_state)
    else:
        seed = "generator"
    meta["training"] = {"method": "k-majority", "max_iter": max_iter, "random_state": seed, **info}
    return Vocabulary(words, descriptor_type, tuple(training_inputs), meta)
