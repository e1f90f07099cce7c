"""Atomic file writes (L0, standard library only).

Outputs are first written to a temporary file in the target folder and then moved over the
target with :func:`os.replace`, so a reader (or an interrupted run) never sees a half-written
file.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from types import TracebackType

__all__ = ["atomic_path"]


class atomic_path:
    """Context manager giving a temporary path next to ``path``; moved onto ``path`` on success.

    The temporary file keeps ``path``'s suffix (hand numpy an open file, not the path: ``np.savez``
    appends ``.npz`` to a name without it, and the empty temporary file would be moved), gets the
    permissions of a normally created file (``mkstemp`` makes it owner-only), and is removed
    when the block raises. Missing parent folders are created.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)

    def __enter__(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=self.path.suffix, dir=self.path.parent)
        os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        self.tmp = Path(tmp)
        return self.tmp

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)
