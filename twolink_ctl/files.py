"""Writing result files so that a failure never leaves half a file.

A file is written under a temporary name beside its final one,
``.NAME.TOKEN.part``, and renamed into place only once it is complete
(:func:`atomic_path`, :func:`atomic_writer`).  ``TOKEN`` names the run that
writes it: a command sets one token for its whole run (:func:`set_run_token`,
inherited by the worker processes it forks), so that when the run is stopped it can
remove exactly its own temporary files (:func:`remove_temporaries`) and
never those of another run writing into the same folder.  Outside a
command, each file gets a token of its own.

>>> import tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> before = set_run_token("1234-cafe0001")
>>> with atomic_writer(folder / "a.txt") as stream:
...     _ = stream.write("complete")
...     temporaries(folder, "1234-cafe0001")[0].name
'.a.txt.1234-cafe0001.part'
>>> (folder / "a.txt").read_text(), temporaries(folder, "1234-cafe0001")
('complete', [])
>>> set_run_token(before)
'1234-cafe0001'
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import os
import re
import secrets
from pathlib import Path

__all__ = ["atomic_writer", "atomic_path", "write_text", "write_csv", "new_run_token", "is_run_token",
           "set_run_token", "current_run_token", "temporaries", "remove_temporaries"]

_token = None


def new_run_token():
    """A token no other run will use: ``"PID-RANDOM"`` (8 hex digits)."""
    return f"{os.getpid()}-{secrets.token_hex(4)}"


def is_run_token(token):
    """True if `token` is one :func:`new_run_token` could have made.

    >>> is_run_token("1234-cafe0001"), is_run_token(""), is_run_token(".*")
    (True, False, False)
    """
    return isinstance(token, str) and re.fullmatch(r"[0-9]+-[0-9a-f]{8}", token) is not None


def current_run_token():
    """The token :func:`set_run_token` set, or None outside a run."""
    return _token


def set_run_token(token):
    """Name this process's temporary files by `token` (letters, digits and ``-``;
    None: one per file).  Returns the previous token."""
    global _token
    if token is not None and not re.fullmatch(r"[A-Za-z0-9-]+", str(token)):
        raise ValueError(f"a run token is letters, digits and '-', got {token!r}")
    previous, _token = _token, token
    return previous


def temporaries(folder, token):
    """The temporary files of the run `token` in `folder` (sorted paths).

    An empty token names no file (``.NAME..part`` is nobody's).
    """
    if not token:
        return []
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    match = re.compile(rf"\..+\.{re.escape(token)}(-\d+)?\.part").fullmatch
    return sorted(Path(folder) / name for name in names if match(name))


def remove_temporaries(folder, token):
    """Remove the temporary files of the run `token` from `folder` (not another
    run's); returns the paths removed."""
    removed = []
    for path in temporaries(folder, token):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed.append(path)
    return removed


def _create_temporary(path, token):
    """Create ``.NAME.TOKEN.part`` beside `path`, exclusively; return its path."""
    for attempt in itertools.count():
        suffix = token if attempt == 0 else f"{token}-{attempt}"
        tmp = path.parent / f".{path.name}.{suffix}.part"
        try:
            # os.open applies the umask, so the result gets the permissions
            # any other new file would.
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            continue
        return tmp


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside `path`; rename it to `path` on success.

    The temporary file is ``.NAME.TOKEN.part`` with the run's token (see
    :func:`set_run_token`).  On any exception, Ctrl-C included, the temporary
    file is removed and `path` is untouched (an older file of that name
    survives).
    """
    path = Path(path)
    tmp = _create_temporary(path, _token or new_run_token())
    try:
        yield tmp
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


def write_text(path, text):
    """Write `text` to `path` (UTF-8), atomically."""
    with atomic_writer(path) as stream:
        stream.write(text)


def write_csv(path, header, rows):
    """Write `rows` (sequences of cells) under `header` to `path` as CSV, atomically."""
    with atomic_writer(path, newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(rows)
    return path
