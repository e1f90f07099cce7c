"""One clear error for a damaged input file (L0, standard library only)."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["reading"]


@contextmanager
def reading(path: str | os.PathLike, what: str, fix: str) -> Iterator[None]:
    """Turn whatever a damaged file makes a parser raise into one ``ValueError`` naming the file.

    ``FileNotFoundError`` and ``ValueError`` messages that already name the file pass
    unchanged; anything else (``KeyError``, ``zlib.error``, ``UnicodeDecodeError``, ``EOFError``,
    ``struct.error``, a ``ValueError`` from deep inside a parser ...) becomes
    ``ValueError("<what> <path> is damaged or not a <what> (<error>); <fix>")``.

    Parameters
    ----------
    path : path-like
        The file being read.
    what : str
        What the file should be, e.g. ``"focus.csv file"``.
    fix : str
        What the user can do, e.g. ``"re-run to write it again"``.
    """
    name = Path(path).name
    try:
        yield
    except FileNotFoundError:
        raise
    except Exception as exc:  # zlib.error, struct.error, zipfile.BadZipFile, KeyError, a parser's ValueError ...
        if isinstance(exc, ValueError) and name in str(exc):
            raise
        raise ValueError(f"{what} {str(path)!r} is damaged or not a {what} ({type(exc).__name__}: {exc}); {fix}") from exc
