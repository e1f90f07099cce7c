"""Versioned on-disk format of the topic model: one ``.npz`` holding the state arrays and a
JSON metadata string. Written atomically (temporary file in the target folder, then rename)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .._fileerrors import describe_read_error, reading
from .._atomic import atomic_path
from ._gibbs import new_scratch
from ._kernels import padded_topics, slot_histograms

FORMAT = "hybridfocus.SpatioTemporalTopicModel"
FORMAT_VERSION = 2
# version 1 also held the sparse sampler's caches (word topic lists, reciprocals), ignored now
READS_VERSIONS = (1, 2)

_ARRAYS = (
    "nwk_", "nk_", "_words_w", "_words_z", "_words_cell", "_cell_start", "_slot_n", "_slot_time", "_nonempty",
    "_n_nonempty", "_slot_stamp_ns", "_active_k", "_offsets", "_rng",
)
#: arrays added after version 2 was first written: files without them get the default
_OPTIONAL = {"_slot_origin_px": lambda m: np.zeros((m._n_slots, 2)),
             "_slot_excluded": lambda m: np.zeros((m._n_slots, m._cell_start.shape[1] - 1), dtype=np.uint8)}
_SCALARS = ("n_frames_", "n_words_seen_", "n_resampled_", "_cap", "_n_slots", "_beta_v")


def save_model(model: Any, path: Any) -> None:
    model._check_fitted()
    path = Path(path)
    params = model.get_params()
    rs = params["random_state"]
    params["random_state"] = rs if rs is None or isinstance(rs, int) else None
    params["neighbourhood_radius"] = list(params["neighbourhood_radius"])
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "params": params,
        "image_wh": list(model.image_wh_),
        "grid_shape": list(model.grid_shape_),
        "scalars": {k: getattr(model, k) for k in _SCALARS},
    }
    arrays = {k.strip("_"): np.ascontiguousarray(getattr(model, k)) for k in (*_ARRAYS, *_OPTIONAL)}
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:  # a file object: numpy adds no ".npz" to the name
        np.savez_compressed(fh, meta=np.array(json.dumps(meta)), **arrays)


def load_model(cls: type, path: Any, vocabulary_size: int | None = None) -> Any:
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"topic model file {str(path)!r} is a folder; give the .npz file model.save() wrote")
    if not path.is_file():
        raise FileNotFoundError(f"topic model file {str(path)!r} does not exist")
    with reading(path, "hybridfocus topic model file", "re-save it with model.save()"):
        return _load_model(cls, path, vocabulary_size)


def _load_model(cls: type, path: Path, vocabulary_size: int | None) -> Any:
    try:
        # our own file handle: numpy leaves its own open when a damaged archive fails half way
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {k: data[k.strip("_")] for k in _ARRAYS}
            optional = {k: data[k.strip("_")] for k in _OPTIONAL if k.strip("_") in data.files}
    except (zipfile.BadZipFile, OSError, ValueError, KeyError, AttributeError) as exc:
        raise ValueError(
            f"{str(path)!r} is not a readable hybridfocus topic model file ({describe_read_error(exc)}); "
            "re-save it with model.save()"
        ) from exc
    if meta.get("format") != FORMAT:
        raise ValueError(f"{str(path)!r} is not a hybridfocus topic model (format {meta.get('format')!r})")
    if meta.get("format_version") not in READS_VERSIONS:
        raise ValueError(
            f"{str(path)!r} has topic-model format version {meta.get('format_version')}, this hybridfocus "
            f"reads versions {', '.join(map(str, READS_VERSIONS))}; re-create the model with this version"
        )
    params = meta["params"]
    params["neighbourhood_radius"] = tuple(params["neighbourhood_radius"])
    if vocabulary_size is not None and int(vocabulary_size) != params["vocabulary_size"]:
        raise ValueError(
            f"{str(path)!r} was built with vocabulary_size={params['vocabulary_size']}, but "
            f"vocabulary_size={vocabulary_size} was expected; use the vocabulary the model was trained with"
        )
    model = cls(**params)
    model._validate_params()
    V, K = params["vocabulary_size"], params["n_topics"]
    if arrays["nwk_"].shape != (V, K):
        raise ValueError(f"{str(path)!r} is corrupt: topic-word counts have shape {arrays['nwk_'].shape}, "
                         f"expected ({V}, {K})")
    nwk = arrays.pop("nwk_")
    for k, v in arrays.items():
        setattr(model, k, np.ascontiguousarray(v))
    for k, v in meta["scalars"].items():
        setattr(model, k, v)
    model.image_wh_ = tuple(meta["image_wh"])
    model.grid_shape_ = tuple(meta["grid_shape"])
    for k, default in _OPTIONAL.items():
        setattr(model, k, np.ascontiguousarray(optional[k]) if k in optional else default(model))
    _check_state(model, path, nwk, V, K)  # the compiled kernels index with these arrays unchecked
    kp = padded_topics(K)
    model._nwk = np.zeros((V, kp), dtype=np.int32)
    model._nwk[:, :K] = nwk
    # the cell histograms are a function of the labels
    model._hist = np.zeros((model._n_slots * (model._cell_start.shape[1] - 1) + 1, kp), dtype=np.float32)
    for s in np.flatnonzero(model._slot_time >= 0):
        slot_histograms(int(s), model._words_z, model._cell_start, model._hist)
    model._scratch = new_scratch(K, len(model._offsets), model._n_slots)
    return model


def _check_state(m: Any, path: Path, nwk: np.ndarray, V: int, K: int) -> None:
    """Shapes and index ranges of the loaded state; a ValueError naming the file and the array."""
    def bad(what: str) -> ValueError:
        return ValueError(f"{str(path)!r} is corrupt: {what}; re-save it with model.save()")

    S, cap = int(m._n_slots), int(m._cap)
    rows, cols = (int(v) for v in m.grid_shape_)
    n_cells = rows * cols
    shapes = {"words_w": (S, cap), "words_z": (S, cap), "words_cell": (S, cap), "cell_start": (S, n_cells + 1),
              "slot_n": (S,), "slot_time": (S,), "nonempty": (S, n_cells), "n_nonempty": (S,), "slot_stamp_ns": (S,),
              "active_k": (1,), "rng": (1,), "nk": (K,), "slot_origin_px": (S, 2), "slot_excluded": (S, n_cells)}
    for name, shape in shapes.items():
        a = getattr(m, "_" + name, getattr(m, name + "_", None))
        if a is None or a.shape != shape:
            raise bad(f"{name} has shape {None if a is None else a.shape}, expected {shape}")
    if m._offsets.ndim != 2 or m._offsets.shape[1] != 3:
        raise bad(f"offsets has shape {m._offsets.shape}, expected (n, 3)")
    if (nwk < 0).any() or not np.isfinite(m.nk_).all():
        raise bad("negative or non-finite topic counts")
    if not 0 <= int(m._active_k[0]) <= K:
        raise bad(f"active topics {int(m._active_k[0])} outside 0..{K}")
    n = m._slot_n
    if (n < 0).any() or (n > cap).any():
        raise bad(f"word counts per slot outside 0..{cap}")
    cs = m._cell_start
    if (cs[:, 0] != 0).any() or (np.diff(cs, axis=1) < 0).any() or (cs[:, -1] != n).any():
        raise bad("cell_start does not run from 0 up to each slot's word count")
    used = np.arange(cap)[None, :] < n[:, None]
    for name, hi in (("words_w", V), ("words_z", K), ("words_cell", n_cells)):
        v = getattr(m, "_" + name)[used]
        if v.size and (v.min() < 0 or v.max() >= hi):
            raise bad(f"{name} holds values outside 0..{hi - 1}")
    ne = m._n_nonempty
    if (ne < 0).any() or (ne > n_cells).any():
        raise bad(f"non-empty cell counts outside 0..{n_cells}")
    listed = np.arange(n_cells)[None, :] < ne[:, None]
    if listed.any() and (m._nonempty[listed].min() < 0 or m._nonempty[listed].max() >= n_cells):
        raise bad(f"non-empty cell list holds cells outside 0..{n_cells - 1}")
