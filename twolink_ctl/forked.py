"""A joblib backend of worker processes forked from this one.

joblib's default backend, loky, starts each worker as a new interpreter,
which must import python-control (and with it SciPy's signal package and
matplotlib) before its first point: 1.2-2.5 s on a 2-core machine, a
quarter of a 64-point sweep.  A worker forked from this process starts in
milliseconds, with every module already imported and every law already
registered (one loaded from a student's file too).

:class:`ForkedBackend` is that, for :class:`joblib.Parallel`: the
standard library's :class:`~concurrent.futures.ProcessPoolExecutor` with
the ``fork`` start method, behind joblib's backend interface, so that a
sweep is still a ``joblib.Parallel`` call with its batching, its
``return_as="generator"`` and its abort.  A fork is safe only where no
other thread runs (a lock another thread holds at the fork stays held for
ever in the child), so :func:`fork_is_safe` says when it may be used:

* on Linux (macOS forbids forking a process that has used its system
  frameworks, Windows cannot fork);
* in the main thread of a process that runs no other thread (the executor
  forks every worker before it starts its own thread);
* outside a daemonic process (such as a worker of another pool).

Elsewhere :func:`twolink_ctl.sweep` keeps joblib's default.

A worker treats the stop signals as the command-line tools' workers do
(:mod:`twolink_ctl.worker_signals`): it ignores SIGINT and SIGHUP, since
stopping the workers is the sweep's job, and dies at once of SIGTERM,
which is how an aborted sweep stops it.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import gc
import multiprocessing
import sys
import threading

from joblib import cpu_count
from joblib.parallel import (AutoBatchingMixin, FallbackToBackend, LokyBackend,
                             ParallelBackendBase, SequentialBackend)

from .worker_signals import become_worker, stop_signals_blocked

__all__ = ["ForkedBackend", "fork_is_safe"]


def fork_is_safe():
    """True where worker processes may be forked from this one now."""
    return (sys.platform.startswith("linux")
            and "fork" in multiprocessing.get_all_start_methods()
            and threading.current_thread() is threading.main_thread()
            and threading.active_count() == 1
            and not multiprocessing.current_process().daemon)


@contextlib.contextmanager
def _frozen_objects():
    """:func:`gc.freeze` for the block: as Python's documentation advises
    before a fork without exec (a sweep ran 12 % faster on 2 workers)."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


class ForkedBackend(AutoBatchingMixin, ParallelBackendBase):
    """joblib's process backend, with workers forked from this process.

    A pool of ``n_jobs`` workers is forked at the first task of a
    ``Parallel`` call and shut down at its end, so no worker outlives the
    call; an aborted call (an exception, a closed generator, Ctrl-C)
    terminates them at once.  Check :func:`fork_is_safe` first.

    Examples
    --------
    >>> import joblib
    >>> from math import sqrt
    >>> if fork_is_safe():
    ...     with joblib.parallel_config(backend=ForkedBackend()):
    ...         print(joblib.Parallel(n_jobs=2)(joblib.delayed(sqrt)(x) for x in (4, 9)))
    ... else:
    ...     print([2.0, 3.0])
    [2.0, 3.0]
    """

    supports_retrieve_callback = True
    uses_threads = False
    supports_sharedmem = False

    def __init__(self, nesting_level=None, inner_max_num_threads=None, **backend_kwargs):
        super().__init__(nesting_level=nesting_level,
                         inner_max_num_threads=inner_max_num_threads, **backend_kwargs)
        self._executor = None
        self._workers, self._others = (), set()

    def effective_n_jobs(self, n_jobs):
        if n_jobs == 0:
            raise ValueError("n_jobs == 0 in Parallel has no meaning")
        if n_jobs is None:
            return 1
        if n_jobs < 0:
            return max(cpu_count() + 1 + n_jobs, 1)
        return n_jobs

    def configure(self, n_jobs=1, parallel=None, **backend_kwargs):
        """Make the pool of a call; joblib's loky backend where forking is not safe."""
        n_jobs = self.effective_n_jobs(n_jobs)
        if n_jobs == 1:
            raise FallbackToBackend(SequentialBackend(nesting_level=self.nesting_level))
        if not fork_is_safe():
            raise FallbackToBackend(LokyBackend(nesting_level=self.nesting_level))
        self.parallel = parallel
        self._executor = concurrent.futures.ProcessPoolExecutor(
            n_jobs, mp_context=multiprocessing.get_context("fork"),
            initializer=become_worker)
        self._others = set(multiprocessing.active_children())
        return n_jobs

    def submit(self, func, callback=None):
        if self._workers == ():
            # The first task forks every worker (before the executor starts
            # its thread): with the stop signals held back meanwhile, and
            # this process's objects frozen out of the garbage collector's
            # reach, so that a worker's collections do not write to (and so
            # copy) every page it shares with this process.
            with stop_signals_blocked(), _frozen_objects():
                future = self._executor.submit(func)
                self._workers = [process for process in multiprocessing.active_children()
                                 if process not in self._others]
        else:
            future = self._executor.submit(func)
        if callback is not None:
            future.add_done_callback(callback)
        return future

    def retrieve_result_callback(self, future):
        return future.result()

    def terminate(self):
        """Shut the pool down at the end of a call; its workers exit."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)
        self._executor, self._workers = None, ()
        self.reset_batch_stats()

    def abort_everything(self, ensure_ready=True):
        """Stop the workers now (SIGTERM) and join them."""
        executor, workers = self._executor, self._workers
        self._executor, self._workers = None, ()
        for process in workers:
            if process.is_alive():
                process.terminate()
        for process in workers:
            process.join()
        if executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)
        if ensure_ready:
            self.configure(n_jobs=self.parallel.n_jobs, parallel=self.parallel)
