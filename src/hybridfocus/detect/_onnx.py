"""onnxruntime session helpers shared by the ONNX backends (imports onnxruntime lazily)."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any, Sequence

from .._validation import check_int

__all__ = ["import_onnxruntime", "check_image_input", "check_model_file", "open_session", "output_shapes", "model_metadata"]

logger = logging.getLogger(__name__)


def import_onnxruntime() -> Any:
    """Import onnxruntime, or raise ImportError with the install hint."""
    try:
        import onnxruntime
    except ImportError as exc:  # pragma: no cover - onnxruntime is a core dependency
        raise ImportError(
            "the ONNX detector backends need onnxruntime: pip install onnxruntime"
        ) from exc
    return onnxruntime


def check_image_input(inp: Any, model_path: Any, kind: str, dtypes: tuple[str, ...] = ("tensor(float)",)) -> None:
    """The session input ``inp`` must take one float image batch, 1 x 3 x H x W (NCHW; a named,
    dynamic batch dimension is allowed): else a ValueError naming the model, at load time rather
    than at the first frame."""
    shp = list(inp.shape)
    batch, chans = (shp[0], shp[1]) if len(shp) == 4 else (None, None)
    if len(shp) != 4 or not (batch == 1 or not isinstance(batch, int)) or chans != 3 or inp.type not in dtypes:
        raise ValueError(
            f"{model_path}: a {kind} model takes one {' or '.join(t[7:-1] for t in dtypes)} image of 1 x 3 x H x W "
            f"(NCHW, BGR/RGB channels first), but its input {inp.name!r} is {inp.type} {shp}; export it with that input "
            "(e.g. NCHW, batch 1, float32)"
        )


def check_model_file(model_path: str | os.PathLike, what: str = "model") -> Path:
    """Return ``model_path`` as a Path after checking it names an existing, non-empty file."""
    if not isinstance(model_path, (str, os.PathLike)):
        raise TypeError(f"{what} path must be a str or os.PathLike, got {type(model_path).__name__}")
    path = Path(model_path).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"{what} file not found: {path}")
    if path.is_dir():
        raise ValueError(f"{what} path {path} is a directory, expected a file")
    if path.stat().st_size == 0:
        raise ValueError(f"{what} file {path} is empty (0 bytes): an interrupted download or copy?")
    return path


def open_session(
    model_path: str | os.PathLike,
    *,
    intra_op_num_threads: int = 1,
    providers: Sequence[str] | None = None,
) -> Any:
    """Open an onnxruntime inference session with explicit threading.

    Parameters
    ----------
    model_path : str or path-like
        ONNX file.
    intra_op_num_threads : int
        Threads inside one operator; 1 (default) keeps a detector on one core, 0 lets
        onnxruntime choose. Inter-op parallelism is off (sequential execution).
    providers : sequence of str, optional
        onnxruntime execution providers; default ``["CPUExecutionProvider"]``.

    Returns
    -------
    onnxruntime.InferenceSession

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If the file is empty, not ONNX, corrupt or cannot be loaded by onnxruntime.
    """
    path = check_model_file(model_path, "ONNX model")
    threads = check_int("intra_op_num_threads", intra_op_num_threads, minimum=0)
    ort = import_onnxruntime()
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.log_severity_level = 3  # errors only; onnxruntime warnings go to stderr, not logging
    chosen = list(providers) if providers is not None else ["CPUExecutionProvider"]
    try:
        session = ort.InferenceSession(str(path), sess_options=opts, providers=chosen)
    except Exception as exc:  # onnxruntime raises its own pybind exception types
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(
            f"cannot load ONNX model {path}: the file is corrupt, truncated or not an ONNX model ({first})"
        ) from exc
    logger.debug("opened %s with %s, intra_op_num_threads=%d", path, session.get_providers(), threads)
    return session


def output_shapes(session: Any) -> list[tuple[str, list]]:
    """(name, shape) of each session output; symbolic dimensions are strings or None."""
    return [(o.name, list(o.shape)) for o in session.get_outputs()]


def model_metadata(session: Any) -> dict[str, str]:
    """The model's custom metadata (ONNX ``metadata_props``), empty when absent."""
    try:
        return dict(session.get_modelmeta().custom_metadata_map)
    except Exception:  # pragma: no cover - defensive: metadata is optional
        return {}


class PicklableSession:
    """Mixin for detectors holding an onnxruntime session in ``_session``: pickled without it
    (sessions cannot be pickled) and reopened from ``model_path`` on unpickling, so that a run's
    checkpoint can hold the detector."""

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_session", None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._session = open_session(self.model_path, intra_op_num_threads=getattr(self, "intra_op_num_threads", 1),
                                     providers=getattr(self, "_providers", None))

