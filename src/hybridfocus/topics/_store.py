"""Versioned on-disk format of the topic model: one ``.npz`` holding the state arrays and a
JSON metadata string. Written atomically (temporary file in the target folder, then rename)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_path
from ._kernels import n_blocks, new_scratch

FORMAT = "hybridfocus.SpatioTemporalTopicModel"
FORMAT_VERSION = 1

_ARRAYS = (
    "nwk_", "_nz_topics", "_nz_len", "_nz_pos", "nk_", "_inv_denom", "_inv_minus", "_words_w", "_words_z", "_words_cell", "_cell_start",
    "_slot_n", "_slot_time", "_nonempty", "_n_nonempty", "_slot_stamp_ns", "_active_k", "_offsets", "_rng",
)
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
    arrays = {k.strip("_"): getattr(model, k) for k in _ARRAYS}
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **arrays)


def load_model(cls: type, path: Any, vocabulary_size: int | None = None) -> Any:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"topic model file {str(path)!r} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {k: data[k.strip("_")] for k in _ARRAYS}
    except (zipfile.BadZipFile, OSError, ValueError, KeyError) as exc:
        raise ValueError(
            f"{str(path)!r} is not a readable hybridfocus topic model file ({exc}); re-save it with model.save()"
        ) from exc
    if meta.get("format") != FORMAT:
        raise ValueError(f"{str(path)!r} is not a hybridfocus topic model (format {meta.get('format')!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{str(path)!r} has topic-model format version {meta.get('format_version')}, this hybridfocus "
            f"reads version {FORMAT_VERSION}; re-create the model with this version"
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
    for k, v in arrays.items():
        setattr(model, k, np.ascontiguousarray(v))
    for k, v in meta["scalars"].items():
        setattr(model, k, v)
    model.image_wh_ = tuple(meta["image_wh"])
    model.grid_shape_ = tuple(meta["grid_shape"])
    model._scratch = new_scratch(K)
    model._s_blocks = np.zeros(n_blocks(K))
    return model
