"""Writing a file atomically: readers (and a killed run) see the old content or the new one, never a torn file.

One helper for every file the package writes in place of another (run records, tuned-value blocks, saved
agents); standard library only.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = ["write_atomically"]


def write_atomically(path: str | os.PathLike[str], write: Callable[[IO[Any]], None], *, binary: bool = False,
                     mode: int | None = None) -> Path:
    """Write ``path`` through a temporary file in the same folder, flushed and fsynced, then renamed over it.

    Args:
        path: the file to (re)write; its folder is created if missing.
        write: fills the open temporary file (``write(handle)``): text in UTF-8, or bytes with ``binary``.
        binary: open the temporary file in binary mode.
        mode: the file's permission bits (None: 0o666 less the umask, as for any file the user writes;
            ``tempfile.mkstemp``'s 0o600 would hide it from others sharing the folder).

    Returns:
        ``path``. On any error the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # the umask applies
    try:
        if mode is not None:
            os.fchmod(descriptor, mode)
        with (os.fdopen(descriptor, "wb") if binary else os.fdopen(descriptor, "w", encoding="utf-8")) as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return path
