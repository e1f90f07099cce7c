"""Motion files for ``hybridfocus run --motion FILE`` (L3).

Two CSV layouts are understood, told apart by the header (extra columns are ignored, column
order is free, lines starting with ``#`` and blank lines are skipped):

* ``t_s,x_m,y_m,yaw_rad`` - robot poses (odometry, INS) in the map frame, REP 103; read as a
  :class:`~hybridfocus.egomotion.PoseTrajectory`, turned into image motion by a camera model;
* ``t_s,dx_px,dy_px`` - image shifts: row i is the shift of the scene in the image from the
  previous row's time to this row's; read as a :class:`~hybridfocus.egomotion.ShiftTrajectory`.

``t_s`` is in the clock of the frame stamps (for video files and image folders: seconds since
the first frame) and must increase strictly. Every value must be a finite number.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from ..egomotion import PoseTrajectory, ShiftTrajectory

__all__ = ["POSE_COLUMNS", "SHIFT_COLUMNS", "read_motion_csv", "write_motion_csv", "MotionFileError"]

POSE_COLUMNS = ("t_s", "x_m", "y_m", "yaw_rad")
SHIFT_COLUMNS = ("t_s", "dx_px", "dy_px")

_FORMATS = f"'{','.join(POSE_COLUMNS)}' (robot poses) or '{','.join(SHIFT_COLUMNS)}' (image shifts)"
#: no value of a motion file is this large (a Unix time in seconds is 1.7e9)
_MAX_ABS = 1e12


class MotionFileError(ValueError):
    """A motion file that cannot be used; the message names the file, the line and the fix."""


def read_motion_csv(path: str | os.PathLike) -> PoseTrajectory | ShiftTrajectory:
    """Read a motion CSV.

    Parameters
    ----------
    path : str or path-like
        The file.

    Returns
    -------
    PoseTrajectory or ShiftTrajectory
        Depending on the header: poses when it has ``x_m, y_m, yaw_rad``, shifts when it has
        ``dx_px, dy_px`` (poses win when it has both).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    MotionFileError (a ValueError)
        Empty file, missing columns, a value that is not a number, NaN or inf, fewer than two
        rows, or times that do not increase strictly; the message gives the line.
    """
    p = Path(path)
    if not p.is_file():
        if p.exists():
            raise MotionFileError(f"motion file {str(p)!r} is not a file")
        raise FileNotFoundError(f"motion file {str(p)!r} does not exist")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MotionFileError(f"motion file {p} is not a text CSV file ({exc.reason}); expected a header {_FORMATS}") from exc
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise MotionFileError(f"motion file {p} is empty; expected a header {_FORMATS} and one row per time")
    header_no, header_line = lines[0]
    header = [h.strip() for h in next(csv.reader([header_line]))]
    cols = {name: j for j, name in reversed(list(enumerate(header)))}
    if all(c in cols for c in POSE_COLUMNS):
        wanted, kind = POSE_COLUMNS, "pose"
    elif all(c in cols for c in SHIFT_COLUMNS):
        wanted, kind = SHIFT_COLUMNS, "shift"
    else:
        best = min((POSE_COLUMNS, SHIFT_COLUMNS), key=lambda w: sum(c not in cols for c in w))
        missing = [c for c in best if c not in cols]
        looks_numeric = all(_is_number(h) for h in header if h)
        hint = " (the first line looks like data: add the header line)" if looks_numeric else ""
        raise MotionFileError(
            f"motion file {p} line {header_no}: header {','.join(header)!r} lacks column(s) {', '.join(missing)}{hint}; "
            f"expected {_FORMATS}"
        )
    values = np.empty((len(lines) - 1, len(wanted)), dtype=np.float64)
    for k, (line_no, line) in enumerate(lines[1:]):
        row = next(csv.reader([line]))
        for j, name in enumerate(wanted):
            idx = cols[name]
            if idx >= len(row) or not row[idx].strip():
                raise MotionFileError(f"motion file {p} line {line_no}: no value in column {name!r}; every row needs {', '.join(wanted)}")
            cell = row[idx].strip()
            try:
                v = float(cell)
            except ValueError:
                raise MotionFileError(f"motion file {p} line {line_no}: {name}={cell!r} is not a number") from None
            if not math.isfinite(v):
                raise MotionFileError(f"motion file {p} line {line_no}: {name} is {cell}; every value must be a finite number")
            if abs(v) > _MAX_ABS:  # beyond any camera's motion; it overflows the boxes' float32 on the way
                raise MotionFileError(f"motion file {p} line {line_no}: {name}={cell} is beyond +-{_MAX_ABS:g}; "
                                      "check the file's units (pixels, metres, radians, seconds)")
            values[k, j] = v
    if values.shape[0] < 2:
        raise MotionFileError(f"motion file {p} has {values.shape[0]} data row(s); at least two times are needed to give motion")
    t = values[:, 0]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise MotionFileError(
            f"motion file {p} line {lines[k + 1][0]}: t_s={t[k]:g} is not after the previous row's t_s={t[k - 1]:g}; "
            "rows must be sorted by strictly increasing time"
        )
    name = f"motion file {p}"
    if kind == "pose":
        return PoseTrajectory(t, values[:, 1], values[:, 2], values[:, 3], name=name)
    return ShiftTrajectory(t, values[:, 1], values[:, 2], name=name)


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def write_motion_csv(path: str | os.PathLike, trajectory: PoseTrajectory | ShiftTrajectory) -> Path:
    """Write a trajectory in the layout :func:`read_motion_csv` reads back.

    Parameters
    ----------
    path : str or path-like
        Output file (overwritten).
    trajectory : PoseTrajectory or ShiftTrajectory
        What to write.

    Returns
    -------
    Path
    """
    p = Path(path)
    if isinstance(trajectory, PoseTrajectory):
        header, cols = POSE_COLUMNS, (trajectory.t_s, trajectory.x_m, trajectory.y_m, trajectory.yaw_rad)
    elif isinstance(trajectory, ShiftTrajectory):
        header, cols = SHIFT_COLUMNS, (trajectory.t_s, trajectory.dx_px, trajectory.dy_px)
    else:
        raise TypeError(f"trajectory must be a PoseTrajectory or ShiftTrajectory, got {type(trajectory).__name__}")
    p.parent.mkdir(parents=True, exist_ok=True)
    with open(p, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        for row in zip(*cols):
            w.writerow([repr(float(v)) for v in row])
    return p
