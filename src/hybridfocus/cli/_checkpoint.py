"""Checkpoints of a run: ``run --checkpoint-every N`` and ``run --resume`` (L3).

A checkpoint is one pickle, ``DIR/checkpoint.pkl`` (gzip-compressed), written atomically every N
frames, between two frames. It holds the whole pipeline (topic model with its random state, interpreter,
ego-motion, hybrid focus, the detector without its onnxruntime session, which is reopened),
the run's counters, the number of frames done, the byte positions of ``focus.csv`` and
of the perplexity records, the run's parameters and the input's name. ``--resume`` cuts both
outputs back to those positions, skips the frames done and goes on. Because a file input
replays deterministically, the outputs are then byte-identical to those of an uninterrupted
run (tested with kill -9 at a random frame).

The pickle is trusted input: load only checkpoints this program wrote (as with any pickle).
"""

from __future__ import annotations

import gzip
import pickle
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._atomic import atomic_path
from .._stats import StageStats, StreamStats
from . import CLIError

__all__ = ["CHECKPOINT_NAME", "RunCounters", "save_checkpoint", "load_checkpoint"]

CHECKPOINT_NAME = "checkpoint.pkl"
_VERSION = 1


@dataclass
class RunCounters:
    """What a run accumulates besides its outputs (bounded: no per-frame lists)."""

    timings: StageStats = field(default_factory=lambda: StageStats(skip_first=2))
    novelties: StreamStats = field(default_factory=StreamStats)
    n_words: StreamStats = field(default_factory=StreamStats)
    n_res: StreamStats = field(default_factory=StreamStats)
    n_focus: int = 0
    n_above_gate: int = 0
    n_detect: int = 0
    decisions: dict[str, int] = field(default_factory=dict)
    grid: tuple[int, int] | None = None
    t_span: list[float] = field(default_factory=lambda: [float("inf"), float("-inf")])
    next_frame: int = 0


def save_checkpoint(out: Path, pipeline: Any, counters: RunCounters, csv_pos: tuple[int, int], part_pos: int,
                    params: dict[str, Any] | None, input_name: str) -> Path:
    """Write ``out/checkpoint.pkl`` atomically (between two frames)."""
    state = {"version": _VERSION, "input": input_name, "params": params or {}, "pipeline": pipeline,
             "counters": counters, "csv_pos": tuple(csv_pos), "part_pos": int(part_pos)}
    path = Path(out) / CHECKPOINT_NAME
    # one run writes a folder's checkpoint: a temporary one left by a process killed while writing is garbage
    for stale in path.parent.glob(f".{path.stem}.*{path.suffix}"):
        stale.unlink(missing_ok=True)
    with atomic_path(path) as tmp:
        # gzip at its fastest level: the background mosaic is a fixed 1024 x 1024 raster mostly
        # unseen, so a 65 MB pickle of a small clip's pipeline becomes about 1 MB
        with gzip.open(tmp, "wb", compresslevel=1) as fh:
            pickle.dump(state, fh, protocol=pickle.HIGHEST_PROTOCOL)
    return path


def load_checkpoint(out: Path, input_name: str, params: dict[str, Any] | None) -> dict[str, Any]:
    """Read ``out/checkpoint.pkl`` and check it belongs to this input and these options."""
    path = Path(out) / CHECKPOINT_NAME
    if not path.is_file():
        raise CLIError(f"--resume: no {CHECKPOINT_NAME} in {str(out)!r}; it is written by a run with --checkpoint-every N")
    try:
        with open(path, "rb") as raw:
            gzipped = raw.read(2) == b"\x1f\x8b"  # checkpoints before compression are plain pickles
        with (gzip.open(path, "rb") if gzipped else open(path, "rb")) as fh:
            state = pickle.load(fh)
    except Exception as exc:  # a damaged or foreign pickle
        raise CLIError(f"--resume: {str(path)!r} is damaged or not a hybridfocus checkpoint ({type(exc).__name__}: {exc}); "
                       "run again without --resume") from exc
    if not isinstance(state, dict) or state.get("version") != _VERSION:
        raise CLIError(f"--resume: {str(path)!r} is not a checkpoint of this hybridfocus version; run again without --resume")
    if state["input"] != input_name:
        raise CLIError(f"--resume: the checkpoint in {str(out)!r} is of {state['input']}, not of {input_name}")
    mine = {k: v for k, v in (params or {}).items() if k not in _NOT_COMPARED}
    theirs = {k: v for k, v in state["params"].items() if k not in _NOT_COMPARED}
    if mine != theirs:
        diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        raise CLIError(f"--resume: options differ from the checkpointed run's ({', '.join(diff)}); give the same options")
    return state


#: options that may differ between the interrupted run and its resumption
_NOT_COMPARED = {"resume", "checkpoint_every", "out"}
