"""Run outputs that survive interruption: focus.csv, perplexity.npz, summary.json (L3).

* :class:`FocusCsvWriter` writes one row per frame and flushes after every row.
* :class:`PerplexityNpzWriter` appends every frame's map to a record file (bounded memory,
  linear I/O) and streams it into the ``.npz`` (atomically) on close; a run killed before that
  leaves the record file, which :func:`read_perplexity` reads.
* :func:`write_json_atomic` writes JSON atomically.
"""

from __future__ import annotations

import csv
import json
import math
import os
import struct
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_path
from .._fileerrors import reading
from ..types import FocusPoint

__all__ = [
    "FOCUS_CSV_HEADER",
    "FOCUS_CSV_HEADER_V1",
    "FOCUS_CSV_HEADER_V2",
    "FocusCsvWriter",
    "PerplexityNpzWriter",
    "read_focus_csv",
    "read_perplexity",
    "partial_path_of",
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
    resume_at : (bytes, rows), optional
        Continue an existing file from a checkpoint: it is cut back to ``bytes`` (which hold
        ``rows`` rows) and appended to.
    """

    def __init__(self, path: str | os.PathLike, resume_at: tuple[int, int] | None = None) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if resume_at is not None:
            size, rows = int(resume_at[0]), int(resume_at[1])
            if not self.path.is_file() or self.path.stat().st_size < size:
                raise ValueError(f"cannot resume {self.path}: it is missing or shorter than the checkpoint says ({size} bytes)")
            self._fh = open(self.path, "r+", newline="", encoding="utf-8")
            self._fh.truncate(size)
            self._fh.seek(size)
            self._csv = csv.writer(self._fh, lineterminator="\n")
            self.n_rows = rows
            return
        self._fh = open(self.path, "w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._fh, lineterminator="\n")
        self._csv.writerow(FOCUS_CSV_HEADER)
        self._fh.flush()
        self.n_rows = 0

    def tell(self) -> int:
        """Bytes written so far (a checkpoint's position)."""
        return self._fh.tell()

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
    with reading(path, "focus.csv file", "it is written by `hybridfocus run`; run it again"):
        return _read_focus_csv(path)


def _read_focus_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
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


_PART_MAGIC = b"HFPMAP01"
_PART_HEADER = struct.Struct("<8sII16s")  # magic, rows, cols, kind (ASCII, NUL-padded)
_CHUNK_FRAMES = 256


def partial_path_of(path: str | os.PathLike) -> Path:
    """The record file next to ``perplexity.npz`` that holds the maps while a run goes on."""
    p = Path(path)
    return p.with_name(p.name + ".part")


class PerplexityNpzWriter:
    """``perplexity.npz``: ``topic`` float32 [frames, rows, cols] (the score maps the focus came
    from; the name is kept from the thesis's topic perplexity), ``kind`` (the map kind, a str),
    ``novelty`` float32 [frames] (NaN where there is none) and ``t_s`` float64 [frames].

    Memory and I/O are bounded: each frame is *appended* to a record file ``<path>.part``
    (flushed every ``flush_every`` frames, default every frame), never rewritten; :meth:`close`
    streams the records into the ``.npz`` (written atomically, ``_CHUNK_FRAMES`` frames at a
    time) and removes the record file. A run killed before :meth:`close` leaves the record
    file, which :func:`read_perplexity` reads (a torn last record is dropped).

    Parameters
    ----------
    path : str or Path
        Output file.
    flush_every : int
        Flush the record file every this many frames (default 1).
    kind : str
        The map kind stored with the maps (settable until the first frame).
    resume_at : int, optional
        Continue the record file from a checkpoint: it is cut back to this many bytes and
        appended to.
    """

    def __init__(self, path: str | os.PathLike, flush_every: int = 1, kind: str = "topic",
                 resume_at: int | None = None) -> None:
        if int(flush_every) < 1:
            raise ValueError(f"flush_every must be >= 1, got {flush_every}")
        self.path = Path(path)
        self.part_path = partial_path_of(self.path)
        self.flush_every = int(flush_every)
        self.kind = kind
        self._shape: tuple[int, int] | None = None
        self._n = 0
        self._dirty = 0
        self._closed = False
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if resume_at is not None:
            size = int(resume_at)
            if not self.part_path.is_file() or self.part_path.stat().st_size < size:
                raise ValueError(f"cannot resume {self.part_path}: it is missing or shorter than the checkpoint says ({size} bytes)")
            shape, kind_on_disk, _, rec = _read_part(self.part_path)
            self._fh = open(self.part_path, "r+b")
            self._fh.truncate(size)
            self._fh.seek(size)
            if size:
                self._shape, self.kind = shape, kind_on_disk or kind
                self._n = (size - _PART_HEADER.size) // rec
            return
        self._fh = open(self.part_path, "wb")

    def append(self, values: np.ndarray, t_s: float, novelty: float = math.nan) -> None:
        """Add one frame's map, shape (rows, cols) (NaN for cells without words), and its novelty."""
        if self._closed:
            raise ValueError(f"{self.path} is closed")
        v = np.asarray(values, dtype=np.float32)
        if v.ndim != 2:
            raise ValueError(f"perplexity values must be 2-D (rows, cols), got shape {v.shape}")
        if self._shape is None:
            kind = str(self.kind).encode("ascii")
            if len(kind) > 16:
                raise ValueError(f"map kind {self.kind!r} is longer than 16 characters")
            self._shape = (int(v.shape[0]), int(v.shape[1]))
            self._fh.write(_PART_HEADER.pack(_PART_MAGIC, *self._shape, kind))
        elif v.shape != self._shape:
            raise ValueError(f"perplexity map shape changed from {self._shape} to {v.shape}")
        self._fh.write(struct.pack("<df", float(t_s), float(novelty)))
        self._fh.write(np.ascontiguousarray(v, dtype="<f4").tobytes())
        self._n += 1
        self._dirty += 1
        if self._dirty >= self.flush_every:
            self.flush()

    def __len__(self) -> int:
        return self._n

    def flush(self) -> None:
        """Push the appended records to the operating system."""
        if not self._closed:
            self._fh.flush()
            self._dirty = 0

    def tell(self) -> int:
        """Bytes of the record file so far (a checkpoint's position)."""
        return self._fh.tell()

    def close(self, keep_records: bool = False) -> None:
        """Write the ``.npz`` from the records (streamed, atomically) and remove the record file
        (kept with ``keep_records``: a checkpoint still points into it)."""
        if self._closed:
            return
        self._fh.close()
        self._closed = True
        _write_npz_from_part(self.part_path, self.path, self.kind)
        if not keep_records:
            self.part_path.unlink(missing_ok=True)

    def __enter__(self) -> "PerplexityNpzWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _read_part(part: Path) -> tuple[tuple[int, int], str, int, int]:
    """Shape, kind, number of whole records and record size of a record file."""
    size = part.stat().st_size
    if size == 0:
        return (0, 0), "", 0, 0
    with open(part, "rb") as fh:
        head = fh.read(_PART_HEADER.size)
    if len(head) < _PART_HEADER.size or head[:8] != _PART_MAGIC:
        raise ValueError(f"{part} is not a hybridfocus perplexity record file (bad header)")
    _, rows, cols, kind = _PART_HEADER.unpack(head)
    rec = 12 + 4 * rows * cols
    return (rows, cols), kind.rstrip(b"\0").decode("ascii"), (size - _PART_HEADER.size) // rec, rec


def _records(part: Path, shape: tuple[int, int], n: int, rec: int):
    """Chunks (t_s float64 (m,), novelty float32 (m,), maps float32 (m, rows, cols)) of a record file."""
    if n == 0:
        return
    dt = np.dtype([("t", "<f8"), ("nov", "<f4"), ("v", "<f4", shape)])
    with open(part, "rb") as fh:
        fh.seek(_PART_HEADER.size)
        for i in range(0, n, _CHUNK_FRAMES):
            m = min(_CHUNK_FRAMES, n - i)
            a = np.frombuffer(fh.read(m * rec), dtype=dt, count=m)
            yield a["t"], a["nov"], a["v"]


def _member(name: str) -> zipfile.ZipInfo:
    # a fixed time stamp: two runs of one input write byte-identical files
    return zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))


def _write_member(zf: zipfile.ZipFile, name: str, dtype: str, shape: tuple[int, ...], chunks) -> None:
    with zf.open(_member(name), "w", force_zip64=True) as fh:
        np.lib.format.write_array_header_2_0(fh, {"descr": np.dtype(dtype).str, "fortran_order": False, "shape": shape})
        for c in chunks:
            fh.write(np.ascontiguousarray(c, dtype=dtype).tobytes())


def _write_npz_from_part(part: Path, path: Path, kind: str) -> None:
    shape, part_kind, n, rec = _read_part(part)
    kind = part_kind or kind
    full = (n, *shape) if n else (0, 0, 0)
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
        _write_member(zf, "topic", "<f4", full, (c[2] for c in _records(part, shape, n, rec)))
        _write_member(zf, "t_s", "<f8", (n,), (c[0] for c in _records(part, shape, n, rec)))
        _write_member(zf, "novelty", "<f4", (n,), (c[1] for c in _records(part, shape, n, rec)))
        with zf.open(_member("kind"), "w") as fh:
            np.lib.format.write_array(fh, np.array(kind))


def read_perplexity(path: str | os.PathLike) -> dict[str, Any]:
    """The arrays of a run's ``perplexity.npz`` (``topic``, ``t_s``, ``novelty``, ``kind``),
    or, for a run that was killed before it closed its outputs, of its record file
    ``perplexity.npz.part`` (whole records only; ``"recovered": True`` then).

    Parameters
    ----------
    path : str or Path
        ``perplexity.npz`` (or the run's output folder).
    """
    p = Path(path)
    if p.is_dir():
        p = p / "perplexity.npz"
    part = partial_path_of(p)
    fix = "it is written by `hybridfocus run`; run it again"
    if p.exists() and not part.exists():
        with reading(p, "perplexity file", fix):
            return _read_npz(p)
    if not part.exists():
        raise FileNotFoundError(f"no {p.name} (nor {part.name}) in {p.parent}: is this a hybridfocus run folder?")
    with reading(part, "perplexity record file", fix):
        return _read_records(part)


def _read_npz(p: Path) -> dict[str, Any]:
    # our own file handle: numpy leaves its own open when a damaged archive fails half way
    with open(p, "rb") as fh:
        z = np.load(fh, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ValueError(f"{p} holds a single array, not the arrays of a perplexity.npz")
        with z:
            out: dict[str, Any] = {k: z[k] for k in z.files}
    out["kind"] = str(out.get("kind", "topic"))
    out["recovered"] = False
    for key, ndim in (("topic", 3), ("t_s", 1), ("novelty", 1)):
        if key not in out or out[key].ndim != ndim:
            raise ValueError(f"{p} has no {ndim}-D {key!r} array")
    return out


def _read_records(part: Path) -> dict[str, Any]:
    shape, kind, n, rec = _read_part(part)
    chunks = list(_records(part, shape, n, rec))
    if chunks:
        t = np.concatenate([c[0] for c in chunks])
        nov = np.concatenate([c[1] for c in chunks])
        maps = np.concatenate([c[2] for c in chunks])
    else:
        t, nov, maps = np.zeros(0), np.zeros(0, np.float32), np.zeros((0, 0, 0), np.float32)
    return {"topic": maps, "t_s": t, "novelty": nov, "kind": kind or "topic", "recovered": True}
