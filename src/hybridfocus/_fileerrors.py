"""One clear error for a damaged input file (L0, standard library only)."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["describe_read_error", "reading"]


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
        raise ValueError(f"{what} {str(path)!r} is damaged or not a {what} ({describe_read_error(exc)}); {fix}") from exc


def describe_read_error(exc: BaseException) -> str:
    """``Type: message`` of a reader's exception; numpy's advice to unpickle a file that is not an
    archive (a video given as a model, say) becomes what it means."""
    if "allow_pickle" in str(exc):
        return "not a NumPy .npz archive"
    return f"{type(exc).__name__}: {exc}"
