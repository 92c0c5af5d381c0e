"""Worker processes forked from this one: the one pool of the commands and of sweeps.

A worker forked from this process starts in milliseconds, with every module
imported and every law registered (one loaded from a student's file too);
joblib's default, loky, starts a new interpreter that imports python-control
first (1.2-2.5 s on a 2-core machine).  :class:`WorkerPool` is the standard
library's :class:`~concurrent.futures.ProcessPoolExecutor` on ``fork`` with
its workers forked at once; :class:`ForkedBackend` is that pool as a joblib
backend, for sweeps; :mod:`twolink_ctl.cli.workers` uses it directly.

* A worker ignores SIGINT, SIGTERM and SIGHUP, which a terminal, ``timeout``
  or ``kill -- -PGID`` send to the whole group: its parent kills (SIGKILL)
  and joins it, and needs no lock a worker may hold for that.  On Linux a
  worker dies with its parent, so a parent killed outright leaves none.
* A fork that fails stops the workers forked so far and is a one-line
  :class:`~twolink_ctl.SimulationError`; so is a worker that dies or whose
  task calls ``sys.exit``.
* What travels is pickled with the pool's own ``reducers``, not a global
  registration.

A fork is safe only where no other thread runs (a lock another thread holds
at the fork stays held for ever in the child): :func:`fork_is_safe`.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import copyreg
import ctypes
import gc
import io
import multiprocessing
import pickle
import signal
import sys
import threading

from joblib import cpu_count
from joblib.parallel import (AutoBatchingMixin, FallbackToBackend, LokyBackend,
                             ParallelBackendBase, SequentialBackend)

from .errors import SimulationError

__all__ = ["STOP_SIGNALS", "WorkerPool", "ForkedBackend", "fork_is_safe"]

#: The signals that stop a command (SIGHUP where the platform has it).
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                     if hasattr(signal, name))

_PR_SET_PDEATHSIG = 1   # from <linux/prctl.h>


def fork_is_safe():
    """True where worker processes may be forked from this one now.

    On Linux (macOS forbids forking a process that has used its system
    frameworks, Windows cannot fork), in the main thread of a process that
    runs no other thread, outside a daemonic process (a worker of a pool).
    """
    return (sys.platform.startswith("linux")
            and "fork" in multiprocessing.get_all_start_methods()
            and threading.current_thread() is threading.main_thread()
            and threading.active_count() == 1
            and not multiprocessing.current_process().daemon)


@contextlib.contextmanager
def _forking():
    """While workers are forked: the stop signals held back (until the
    workers ignore them), and :func:`gc.freeze`, as Python's documentation
    advises before a fork without exec, so that a worker's collections do not
    copy every page it shares with this process (a sweep ran 12 % faster).
    """
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _start_worker(initializer, initargs):
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    if sys.platform.startswith("linux"):
        # Ignoring SIGTERM, a worker must not outlive a parent killed outright.
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if initializer is not None:
        initializer(*initargs)


def _dumps(value, reducers):
    stream = io.BytesIO()
    pickler = pickle.Pickler(stream, pickle.HIGHEST_PROTOCOL)
    pickler.dispatch_table = {**copyreg.dispatch_table, **reducers}
    pickler.dump(value)
    return stream.getvalue()


def _run(message, reducers):
    """In a worker: one pickled ``(function, args)``; its value, pickled."""
    function, args = pickle.loads(message)
    try:
        value = function(*args)
    except SystemExit as stop:
        # Let through, it would end the worker and then the command; it is a
        # failure of this task (a law of one's own that calls sys.exit).
        raise SimulationError(f"the work in a worker process called "
                              f"sys.exit({stop.code!r})") from None
    return _dumps(value, reducers)


class WorkerPool:
    """`processes` worker processes, forked now, for a ``with`` block.

    ``initializer(*initargs)`` runs in each worker as it starts; `reducers`,
    ``{type: reduce function}`` as in :mod:`copyreg`, say how what travels
    between the processes is pickled.  The block's end closes the pool and
    joins its workers once they have finished; an exception (a stop
    signal, a failed task) kills them first.

    Examples
    --------
    >>> from math import sqrt
    >>> if fork_is_safe():
    ...     with WorkerPool(2) as pool:
    ...         print([pool.result(pool.submit(sqrt, x)) for x in (4, 9)])
    ... else:
    ...     print([2.0, 3.0])
    [2.0, 3.0]
    """

    def __init__(self, processes, initializer=None, initargs=(), reducers=None):
        self.reducers = dict(reducers or {})
        others = set(multiprocessing.active_children())
        with _forking():
            self._executor = concurrent.futures.ProcessPoolExecutor(
                processes, mp_context=multiprocessing.get_context("fork"),
                initializer=_start_worker, initargs=(initializer, initargs))
            failure = None
            try:
                # The first task forks every worker, before the executor
                # starts its thread.
                started = self.submit(int)
            except OSError as err:
                failure = err
            self.workers = [p for p in multiprocessing.active_children() if p not in others]
        if failure is not None:
            self.stop()
            raise SimulationError(f"cannot start {processes} worker processes: "
                                  f"{failure.strerror or failure} (ask for fewer jobs)")
        try:
            self.result(started)
        except BaseException:
            self.stop()
            raise

    def submit(self, function, *args):
        """Run ``function(*args)`` in a worker; a future for :meth:`result`."""
        return self._executor.submit(_run, _dumps((function, args), self.reducers),
                                     self.reducers)

    def result(self, future, timeout=None):
        """The value of a future of :meth:`submit`, or a SimulationError if a worker died."""
        try:
            return pickle.loads(future.result(timeout))
        except concurrent.futures.process.BrokenProcessPool:
            raise SimulationError("a worker process ended unexpectedly (it was killed, or "
                                  "its work ended the process: os._exit?)") from None

    def close(self):
        """Let the workers finish what they have, then join them."""
        self._executor.shutdown(wait=True)

    def stop(self):
        """Kill the workers now and join them; what they had is cancelled."""
        for process in self.workers:
            with contextlib.suppress(OSError):
                process.kill()
        for process in self.workers:
            process.join()
        self._executor.shutdown(wait=True, cancel_futures=True)

    def __enter__(self):
        return self

    def __exit__(self, kind, error, traceback):
        self.stop() if error is not None else self.close()
        return False


class ForkedBackend(AutoBatchingMixin, ParallelBackendBase):
    """joblib's process backend on a :class:`WorkerPool`.

    A pool of ``n_jobs`` workers is forked as a ``Parallel`` call starts and
    closed at its end; an aborted call (an exception, a closed generator,
    Ctrl-C) kills them at once.  Where forking is not safe, joblib's loky.

    Examples
    --------
    >>> import joblib
    >>> from math import sqrt
    >>> with joblib.parallel_config(backend=ForkedBackend()):
    ...     print(joblib.Parallel(n_jobs=2)(joblib.delayed(sqrt)(x) for x in (4, 9)))
    [2.0, 3.0]
    """

    supports_retrieve_callback = True
    uses_threads = False
    supports_sharedmem = False

    def __init__(self, nesting_level=None, inner_max_num_threads=None, **backend_kwargs):
        super().__init__(nesting_level=nesting_level,
                         inner_max_num_threads=inner_max_num_threads, **backend_kwargs)
        self._pool = None

    def effective_n_jobs(self, n_jobs):
        if n_jobs == 0:
            raise ValueError("n_jobs == 0 in Parallel has no meaning")
        if n_jobs is None:
            return 1
        return max(cpu_count() + 1 + n_jobs, 1) if n_jobs < 0 else n_jobs

    def configure(self, n_jobs=1, parallel=None, **backend_kwargs):
        n_jobs = self.effective_n_jobs(n_jobs)
        if n_jobs == 1:
            raise FallbackToBackend(SequentialBackend(nesting_level=self.nesting_level))
        if not fork_is_safe():
            raise FallbackToBackend(LokyBackend(nesting_level=self.nesting_level))
        self.parallel = parallel
        self._pool = WorkerPool(n_jobs)
        return n_jobs

    def submit(self, func, callback=None):
        future = self._pool.submit(func)
        if callback is not None:
            future.add_done_callback(callback)
        return future

    def retrieve_result_callback(self, future):
        return self._pool.result(future)

    def terminate(self):
        if self._pool is not None:
            self._pool.close()
        self._pool = None
        self.reset_batch_stats()

    def abort_everything(self, ensure_ready=True):
        if self._pool is not None:
            self._pool.stop()
        self._pool = None
        if ensure_ready:
            self.configure(n_jobs=self.parallel.n_jobs, parallel=self.parallel)
