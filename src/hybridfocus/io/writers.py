"""Run outputs that survive interruption: focus.csv, perplexity.npz, summary.json (L3).

* :class:`FocusCsvWriter` writes one row per frame and flushes after every row.
* :class:`PerplexityNpzWriter` keeps the maps in memory and rewrites the ``.npz``
  atomically (temporary file + ``os.replace``) every ``flush_every`` frames and on close,
  so the file on disk is always complete and at most ``flush_every - 1`` frames behind.
* :func:`write_json_atomic` writes JSON atomically.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_path
from ..types import FocusPoint

__all__ = [
    "FOCUS_CSV_HEADER",
    "FOCUS_CSV_HEADER_V1",
    "FOCUS_CSV_HEADER_V2",
    "FocusCsvWriter",
    "PerplexityNpzWriter",
    "read_focus_csv",
    "write_json_atomic",
    "atomic_path",
]

#: the ten columns of the bottom-up issue, the hybrid focus's ``label,decision``, then the
#: described frame's ``novelty`` (the novelty gate's score; empty for the thesis interpreter)
FOCUS_CSV_HEADER = ("frame", "t_s", "x_px", "y_px", "score", "source", "x0_px", "y0_px", "x1_px", "y1_px", "label", "decision",
                    "novelty")
#: headers of focus.csv files written before ``label,decision`` and ``novelty`` were added (still readable)
FOCUS_CSV_HEADER_V1 = FOCUS_CSV_HEADER[:10]
FOCUS_CSV_HEADER_V2 = FOCUS_CSV_HEADER[:12]
_TEXT_COLUMNS = ("source", "label", "decision")


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as indented JSON, atomically; numpy values and non-finite floats (-> null) are handled."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(_jsonable(obj), indent=2, allow_nan=False) + "\n")
    return path


def _fmt(x: float | None, digits: int = 2) -> str:
    return "" if x is None else f"{x:.{digits}f}"


class FocusCsvWriter:
    """``focus.csv``: one row per input frame, flushed as it is written.

    Columns ``frame,t_s,x_px,y_px,score,source,x0_px,y0_px,x1_px,y1_px,label,decision``;
    position and box are empty without focus (``source`` = ``none``). ``label`` (the class of
    a top-down focus or of the known object that explains a ``known_object`` decision) and
    ``decision`` (the hybrid focus's: ``novel_target``, ``tracking``, ``known_object``,
    ``object_of_interest``, ``none``) come from the focus point and are empty in bottom-up mode.
    ``novelty`` is the frame's novelty score (empty when there is none: thesis interpreter,
    warm-up, frame 0).

    Parameters
    ----------
    path : str or Path
        Output file (overwritten).
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._fh, lineterminator="\n")
        self._csv.writerow(FOCUS_CSV_HEADER)
        self._fh.flush()
        self.n_rows = 0

    def write(self, frame: int, t_s: float, focus: FocusPoint, novelty: float | None = None) -> None:
        """Append the row of one frame and flush."""
        if focus.has_focus:
            x, y = focus.xy_px
            box = focus.box_xyxy_px
            b = [None] * 4 if box is None else [float(v) for v in box]
            row = [int(frame), f"{t_s:.6f}", _fmt(x), _fmt(y), f"{focus.score:.6g}", focus.source, *(_fmt(v) for v in b)]
        else:
            row = [int(frame), f"{t_s:.6f}", "", "", f"{focus.score:.6g}", "none", "", "", "", ""]
        row += [focus.label, focus.decision]
        row.append("" if novelty is None or not math.isfinite(novelty) else f"{novelty:.4f}")
        self._csv.writerow(row)
        self._fh.flush()
        self.n_rows += 1

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()

    def __enter__(self) -> "FocusCsvWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_focus_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a ``focus.csv`` into columns: numeric columns float64 (NaN when empty); ``source``,
    ``label`` and ``decision`` str. Files without ``label,decision`` or ``novelty`` (written by
    earlier versions) are read too, with those columns empty."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header = tuple(rows[0]) if rows else ()
    if header not in (FOCUS_CSV_HEADER, FOCUS_CSV_HEADER_V1, FOCUS_CSV_HEADER_V2):
        raise ValueError(f"{path} is not a focus.csv: expected header {','.join(FOCUS_CSV_HEADER)}")
    body = [r + [""] * (len(FOCUS_CSV_HEADER) - len(r)) for r in rows[1:]]
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(FOCUS_CSV_HEADER):
        col = [r[j] for r in body]
        if name in _TEXT_COLUMNS:
            out[name] = np.array(col, dtype=str)
        else:
            out[name] = np.array([float(v) if v != "" else np.nan for v in col], dtype=np.float64)
    out["frame"] = out["frame"].astype(np.int64)
    return out


class PerplexityNpzWriter:
    """``perplexity.npz``: ``topic`` float32 [frames, rows, cols] (the score maps the focus came
    from; the name is kept from the thesis's topic perplexity), ``kind`` (the map kind, a str),
    ``novelty`` float32 [frames] (NaN where there is none) and ``t_s`` float64 [frames].

    Parameters
    ----------
    path : str or Path
        Output file.
    flush_every : int
        Rewrite the file (atomically) every this many frames; always on :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike, flush_every: int = 25) -> None:
        if int(flush_every) < 1:
            raise ValueError(f"flush_every must be >= 1, got {flush_every}")
        self.path = Path(path)
        self.flush_every = int(flush_every)
        self._maps: list[np.ndarray] = []
        self._t: list[float] = []
        self._novelty: list[float] = []
        self.kind = "topic"
        self._dirty = 0
        self.flush()

    def append(self, values: np.ndarray, t_s: float, novelty: float = math.nan) -> None:
        """Add one frame's map, shape (rows, cols) (NaN for cells without words), and its novelty."""
        v = np.asarray(values, dtype=np.float32)
        if v.ndim != 2:
            raise ValueError(f"perplexity values must be 2-D (rows, cols), got shape {v.shape}")
        if self._maps and v.shape != self._maps[0].shape:
            raise ValueError(f"perplexity map shape changed from {self._maps[0].shape} to {v.shape}")
        self._maps.append(v.copy())
        self._t.append(float(t_s))
        self._novelty.append(float(novelty))
        self._dirty += 1
        if self._dirty >= self.flush_every:
            self.flush()

    def __len__(self) -> int:
        return len(self._maps)

    def flush(self) -> None:
        """Rewrite the file with everything appended so far."""
        topic = np.stack(self._maps) if self._maps else np.zeros((0, 0, 0), np.float32)
        with atomic_path(self.path) as tmp:
            np.savez(tmp, topic=topic.astype(np.float32), t_s=np.asarray(self._t, dtype=np.float64), kind=np.array(self.kind),
                     novelty=np.asarray(self._novelty, dtype=np.float32))
        self._dirty = 0

    def close(self) -> None:
        self.flush()

    def __enter__(self) -> "PerplexityNpzWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
