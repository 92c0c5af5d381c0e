"""A run's output folder: its lock, its files, its record ``run.json``.

:class:`OutputRun` is the one place where a command touches its folder::

    with OutputRun(args.out, scenario, laws, command) as out:
        out.writer(out.path / "ct.csv", result.to_csv)
        out.outcome("ct", "ok")
        status = out.finish()

- The folder (and missing parents) is created; if the command then ends
  with a usage error, the folders it created are removed again.
- The folder belongs to one run at a time: a :mod:`filelock` lock on
  :data:`LOCK_NAME` in it.  A second run into a busy folder is a
  :class:`~twolink_ctl.cli.stop.UsageError` (exit 2) that writes nothing.
  A lock left by a run that was killed outright is stale (the kernel
  released it with the process): the next run takes it over and removes
  that run's temporary files.
- Every file is written under a temporary name named by the run's token
  (:mod:`twolink_ctl.files`) and renamed into place; on any ending the
  run's own temporary files are removed, and no other run's.
- ``run.json`` is written once, atomically, at the end, with a true
  ``status``: ``"ok"``, ``"diverged"``, ``"failed"`` or ``"interrupted"``.
  Until then the previous run's complete record stays as it was; a run
  that ends in any other way than a usage error replaces it.
"""

from __future__ import annotations

import contextlib
import errno
import itertools
import json
import math
import os
import platform
import stat as _stat
import tempfile
import time
from pathlib import Path

import filelock

from .. import files
from ..errors import ParameterError, first_line
from ..sweep_result import STATUSES
from .stop import UsageError, check_stop, signals_deferred

__all__ = ["OutputRun", "FileWriter", "LOCK_NAME", "RECORD_NAME", "RUN_STATUSES",
           "OUTCOMES", "versions"]

#: The lock file of a folder in use (removed again when the run ends).
LOCK_NAME = ".twolink_ctl.lock"

#: The record of the last run into a folder.
RECORD_NAME = "run.json"

#: The values of ``run.json``'s ``status``, from the best to the worst.
RUN_STATUSES = ("ok", "unstable", "diverged", "failed", "interrupted")

# How much the folder probe writes [bytes]: room for a small file.
_PROBE_BYTES = 4096

# How long to try for the lock [s]: a busy folder is refused after it.
_LOCK_RETRY = 0.1

#: What a law's entry in ``run.json``'s ``outcomes`` may say.
OUTCOMES = STATUSES


def versions():
    """Versions of this package, its dependencies and Python."""
    from importlib.metadata import PackageNotFoundError, version

    found = {}
    for name in ("twolink_ctl", "control", "numpy", "scipy", "matplotlib"):
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = None
    found["python"] = platform.python_version()
    return found


class FileWriter:
    """Writes files one by one; one that cannot be written is noted, not fatal.

    A folder in the way of one figure, or a full disk, costs that file (and
    :attr:`problems` gets ``"cannot write PATH: reason"``) while the others
    are still tried; :attr:`written` lists the paths written.  Picklable,
    so a worker process can bring back what it wrote.
    """

    def __init__(self):
        self.written, self.problems = [], []

    def __call__(self, path, write):
        """Call ``write(path)``; return True if it wrote `path`.

        Each file is a step of the command: a stop signal that came is
        acted on before it (:func:`~twolink_ctl.cli.stop.check_stop`).
        """
        check_stop()
        try:
            write(path)
        except (OSError, ValueError, ArithmeticError, RuntimeError) as err:
            # A full disk, a folder in the way, or a figure that the
            # renderer cannot draw: this file is lost, the run goes on.
            self.problems.append(f"cannot write {path}: {first_line(err)}")
            return False
        self.written.append(Path(path))
        return True

    def extend(self, other):
        """Take over what another writer (e.g. a worker's) wrote and missed."""
        self.written += other.written
        self.problems += other.problems


class OutputRun:
    """One run's hold on its output folder `path`, from its first file to its record.

    `scenario`, `laws` (how the record names them, so that ``--model
    run.json`` finds them again: :func:`~twolink_ctl.cli.common.law_spec`)
    and `command` (the command line, as words) go into the record, and so
    do the command's own keys, ``details(files, status) -> dict`` (`files`:
    the sorted names written; by default ``{"files": files}``).  The
    :attr:`writer` says what was written and what failed, :attr:`notes`
    what is worth a warning (a stale lock taken over), :attr:`status` the
    run's status once the record is written.
    """

    def __init__(self, path, scenario, laws, command, details=None):
        self.path = Path(path)
        self.scenario, self.laws, self.command = scenario, list(laws), list(command)
        self.details = details or (lambda names, status: {"files": names})
        self.writer, self.notes, self.outcomes = FileWriter(), [], {}
        self.status = self.token = self._lock = self._since = None
        self._created, self._stale = [], {}
        self._previous_token = False   # the token before this run's: False until set

    # -- the folder -------------------------------------------------------------

    def __enter__(self):
        try:
            with signals_deferred():   # a lock taken is a lock released
                try:
                    self._make_folder()
                    self._probe()
                    self.token = files.new_run_token()
                    self._acquire_lock()
                except BaseException:
                    self._remove_created_folders()
                    raise
                self._previous_token = files.set_run_token(self.token)
        except KeyboardInterrupt as stop:
            # A signal that came while the folder was being taken: give it back.
            if self._previous_token is not False:
                self.__exit__(type(stop), stop, stop.__traceback__)
            raise
        return self

    def _make_folder(self):
        if self.path.exists() and not self.path.is_dir():
            raise self._not_a_folder()
        missing = itertools.takewhile(lambda folder: not folder.exists(),
                                      (self.path, *self.path.parents))
        try:
            for folder in reversed(list(missing)):
                folder.mkdir()
                self._created.append(folder)
        except FileExistsError:
            if not self.path.is_dir():
                raise self._not_a_folder() from None
        except OSError as err:
            raise self._unwritable(err) from None

    def _not_a_folder(self):
        return UsageError(f"output folder {str(self.path)!r} is a file, not a folder")

    def _probe(self):
        # A nameless file with a little data in it: a folder we may not
        # write to, or a disk that is already full, is found before the run.
        try:
            with tempfile.TemporaryFile(dir=self.path) as probe:
                probe.write(b"\0" * _PROBE_BYTES)
                probe.flush()
                os.fsync(probe.fileno())
        except OSError as err:
            raise self._unwritable(err) from None

    def _unwritable(self, err):
        return UsageError(f"cannot write to output folder {str(self.path)!r}: "
                          f"{err.strerror or err}")

    def _remove_created_folders(self):
        for folder in reversed(self._created):
            with contextlib.suppress(OSError):
                folder.rmdir()   # only if empty: nothing of anyone else's goes
        self._created = []

    # -- the lock ---------------------------------------------------------------

    def _acquire_lock(self):
        lock_path = self.path / LOCK_NAME
        # filelock opens the file without following a symbolic link (ELOOP)
        # and leaves its text alone; _hold checks and writes it while it is
        # held, and a failure there gives the lock back.  Its timeout lets it
        # retry when the run before removed the file between our open and
        # our lock.
        lock = filelock.FileLock(lock_path, timeout=_LOCK_RETRY, thread_local=False,
                                 on_acquired=self._hold)
        try:
            lock.acquire()
        except filelock.Timeout:
            raise UsageError(_busy_message(self.path, _read_lock(lock_path))) from None
        except OSError as err:
            if err.errno == errno.ELOOP:
                raise self._not_plain() from None
            if err.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL):
                self.notes.append(f"cannot lock output folder {self.path} "
                                  f"({err.strerror}); another run could write into it")
                return
            raise self._unwritable(err) from None
        self._lock = lock
        self._take_over(self._stale)

    def _hold(self, fd):
        """With the lock: refuse a linked file, read what the run before left, write ours.

        A symbolic or hard link planted in its place would make the run
        overwrite the file it points to, outside the folder.
        """
        stat = os.fstat(fd)
        if not _stat.S_ISREG(stat.st_mode) or stat.st_nlink != 1:
            raise self._not_plain()
        self._stale = _read_lock(self.path / LOCK_NAME)
        record = json.dumps({"pid": os.getpid(), "token": self.token,
                             "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                             "command": self.command})
        try:
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, record.encode() + b"\n")
            # The file system's own clock: what is modified after this, in a
            # folder that only this run may write, is this run's.
            self._since = os.fstat(fd).st_mtime_ns
        except OSError as err:
            raise self._unwritable(err) from None

    def _not_plain(self):
        return UsageError(f"output folder {str(self.path)!r}: {LOCK_NAME} is not a plain "
                          "file of its own (a link?); remove it if no run is using the folder")

    def _take_over(self, stale):
        """Remove the temporary files of a killed run that left its lock behind.

        Only a token of the form this package writes names files to remove:
        a planted lock must not make the run delete anyone's files.
        """
        token = stale.get("token")
        if not files.is_run_token(token):
            return
        removed = files.remove_temporaries(self.path, token)
        who = f"process {stale.get('pid')}" if stale.get("pid") else "a run"
        self.notes.append(
            f"output folder {self.path} was left locked by {who}, which is gone; "
            f"taking it over" + (f" (removed its {len(removed)} temporary "
                                 f"file{'s' if len(removed) != 1 else ''})" if removed else ""))

    def _release_lock(self):
        if self._lock is None:
            return
        # Remove the file while still holding the lock; a run that opened
        # it meanwhile sees that it is gone (filelock checks the inode) and retries.
        with contextlib.suppress(OSError):
            os.unlink(self.path / LOCK_NAME)
        self._lock.release()
        self._lock = None

    # -- outcomes -----------------------------------------------------------------

    def outcome(self, law, status, reason=None):
        """Note how the run of `law` (its name) ended: one of :data:`OUTCOMES`."""
        if status not in OUTCOMES:
            raise ValueError(f"unknown outcome {status!r}")
        self.outcomes[law] = {"status": status, "reason": reason}

    def run_status(self, ending=None):
        """``"ok"``, ``"unstable"``, ``"diverged"``, ``"failed"`` or ``"interrupted"``.

        `ending` is the exception that ended the command early, if any.
        """
        ends = {entry["status"] for entry in self.outcomes.values()}
        if ending is not None:
            return "interrupted" if isinstance(ending, KeyboardInterrupt) else "failed"
        if ends & {"failed", "stopped"} or self.writer.problems:
            return "failed"
        return next((status for status in ("diverged", "unstable") if status in ends), "ok")

    # -- the end ----------------------------------------------------------------

    def finish(self):
        """Write ``run.json`` (atomically) and return the run's status.

        If the record itself cannot be written, that is one more problem
        (in :attr:`writer`), the status returned is ``"failed"``, and the
        file on disk is still the previous record.
        """
        with signals_deferred():
            return self._write_record()

    def _write_record(self, ending=None):
        status = self.run_status(ending)
        names = sorted({p.name for p in self.writer.written} | {RECORD_NAME})
        record = {"scenario": self.scenario.to_dict(), "laws": self.laws,
                  "versions": versions(), "command": self.command, "status": status}
        if self.outcomes:
            record["outcomes"] = self.outcomes
        record.update(self.details(names, status))

        def dump(target):
            files.write_text(target, json.dumps(_json_safe(record), indent=2,
                                                allow_nan=False) + "\n")

        self.status = status if self.writer(self.path / RECORD_NAME, dump) else "failed"
        return self.status

    def _adopt_unreported_files(self):
        """Count in the files this run wrote but never heard of.

        A worker stopped by a signal may have written files whose news never
        came back; the lock says no other run wrote into the folder since
        it was taken, so every file modified since then is this run's.
        """
        if self._since is None:
            return
        known = {Path(p).name for p in self.writer.written}
        try:
            entries = list(os.scandir(self.path))
        except OSError:
            return
        for entry in entries:
            if entry.name in known or entry.name.startswith(".") or entry.name == RECORD_NAME:
                continue   # the lock and temporary files start with "."
            with contextlib.suppress(OSError):
                if entry.is_file(follow_symlinks=False) and \
                        entry.stat(follow_symlinks=False).st_mtime_ns >= self._since:
                    self.writer.written.append(self.path / entry.name)

    def __exit__(self, kind, error, traceback):
        usage = isinstance(error, (UsageError, ParameterError))
        with signals_deferred():
            try:
                if self.status is None and error is not None and not usage:
                    self._adopt_unreported_files()
                    self._write_record(ending=error)
            finally:
                files.set_run_token(self._previous_token)
                files.remove_temporaries(self.path, self.token)
                self._release_lock()
                if usage:
                    self._remove_created_folders()
        return False


def _json_safe(value):
    """`value` with infinite and missing numbers as the strings "inf", "-inf", "nan".

    The convention of the analysis reports: the record stays valid JSON
    (``allow_nan=False``) whatever a diverged run measured.
    """
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {key: _json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(item) for item in value]
    return value


def _read_lock(path):
    """What the lock file's holder wrote about itself ({} if nothing), never through a link."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | os.O_NONBLOCK)
        try:
            text = os.read(fd, 4096).decode("utf-8", "replace")
        finally:
            os.close(fd)
        data = json.loads(text) if text.strip() else {}
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _busy_message(path, holder):
    who = f"process {holder['pid']}" if holder.get("pid") else "another process"
    since = f" since {holder['started']}" if holder.get("started") else ""
    return (f"output folder {str(path)!r} is in use by another run ({who}{since}); "
            "wait for it to finish or choose another --out")

