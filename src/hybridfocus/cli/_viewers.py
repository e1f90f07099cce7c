"""Recordings for a viewer, opened from the ``--mcap`` and ``--rerun`` options: Foxglove's MCAP
(:mod:`hybridfocus.io.foxglove_mcap`) and Rerun's .rrd (:mod:`hybridfocus.io.rerun_rrd`), with one
interface (``write``, ``write_pose``, ``write_robot``, ``close``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import CLIError

__all__ = ["open_viewers"]


def open_viewers(mcap: str | Path | None = None, rerun: str | Path | None = None) -> list[Any]:
    """The writers asked for (none: an empty list); a missing SDK or a bad path is a CLIError
    naming the option, and what was opened before it is closed again."""
    opened: list[Any] = []
    for flag, path in (("--mcap", mcap), ("--rerun", rerun)):
        if path is None:
            continue
        p = Path(path)
        if p.is_dir() or (p.exists() and not p.is_file()):  # else found only when the recording is moved into place
            for w in opened:
                w.close()
            what = "a folder" if p.is_dir() else "not a regular file (a device, a pipe?)"
            raise CLIError(f"{flag} {path}: is {what}; give a file name, e.g. "
                           f"{(p if p.is_dir() else p.parent) / ('run' + ('.mcap' if flag == '--mcap' else '.rrd'))}")
        try:
            if flag == "--mcap":
                from ..io.foxglove_mcap import FoxgloveMcapWriter as Writer
            else:
                from ..io.rerun_rrd import RerunWriter as Writer
            opened.append(Writer(path))
        except (ImportError, ValueError, OSError) as exc:
            for w in opened:
                w.close()
            raise CLIError(f"{flag} {path}: {exc}") from None
    return opened
