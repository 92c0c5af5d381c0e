"""Writing result files so that a failure never leaves half a file."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_writer", "atomic_path"]


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside `path`; rename it to `path` on success.

    On any exception the temporary file is removed and `path` is untouched
    (an older file of that name survives).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part",
                               dir=path.parent)
    os.close(fd)
    # mkstemp makes the file private (0600); a result file should get the
    # permissions any other new file would.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_writer(path, mode="w", **open_kwargs):
    """Open a temporary file for writing; it becomes `path` on success."""
    with atomic_path(path) as tmp:
        open_kwargs.setdefault("encoding", None if "b" in mode else "utf-8")
        with open(tmp, mode, **open_kwargs) as stream:
            yield stream
