"""Worker processes that never outlive their command.

:func:`results_in_stages` runs a function over tasks, in this process or in
a pool of worker processes, and yields the results in the tasks' order.
Each task's outcome (a simulation, an analysis) may be followed by more
tasks on it (its figures), which the pool starts as soon as the outcome is
in, so that every worker draws even when there is a single law.  However
the command ends (an exception, Ctrl-C, SIGTERM, SIGHUP), the workers are
stopped and joined before the ``with`` block is left, so no worker writes a
file after the command has gone; the temporary files a stopped worker
leaves are the run's own (:mod:`twolink_ctl.files`), which
:class:`~twolink_ctl.cli.output.OutputRun` removes.

The stop signals are the command's to handle: a worker ignores SIGINT (a
Ctrl-C on the terminal reaches every process of the group) and SIGHUP, and
dies at once of SIGTERM, which is how the pool stops it.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os

from .. import files
from ..worker_signals import become_worker, block_stop_signals, unblock_stop_signals
from .stop import signals_deferred

__all__ = ["results_in_stages", "default_jobs"]

_INTERRUPTED = "interrupted"   # what a worker returns for a KeyboardInterrupt
_slots = None                  # in a worker: the shared progress of every task


def default_jobs():
    """Worker processes to use: one per available CPU."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def _joined(pool):
    """`pool` for the block: closed and joined after it; stopped at once if
    the block ends by an exception (a stop signal, a closed generator)."""
    try:
        yield pool
        pool.close()
        pool.join()
    except BaseException:
        with signals_deferred():
            pool.terminate()
            pool.join()
        raise


@contextlib.contextmanager
def results_in_stages(function, tasks, follow_up, jobs=1, *, draws=False, progress=None,
                      first_share=0.5):
    """Yield ``(outcome, values)`` for each task, in order: its outcome, then more work on it.

    Parameters
    ----------
    function : callable
        The first stage, a module-level function (it is sent to the workers
        by name): ``function(*task, progress=report)`` gives the task's
        outcome; ``report(t, tf)`` tells how far it has come (simulated
        time `t` of `tf` [s]).
    tasks : list of tuple
        The positional arguments of each first-stage call (picklable).
    follow_up : callable
        ``follow_up(index, outcome)`` gives the further work on the outcome
        of task `index`, a list of ``(callable, args)`` (module-level
        callables, picklable arguments); their values, in that order, are
        the task's `values`.  Called in this process as soon as the outcome
        is in.
    jobs : int
        With more than one, a pool of `jobs` worker processes runs every
        stage (the follow-ups of a task start while other tasks are still
        in their first stage); else everything runs here, one task after
        another.
    draws : bool
        The workers draw figures: give them matplotlib's file-only backend.
    progress : callable, optional
        ``progress(fractions)``, each task's fraction done (0 to 1).
    first_share : float
        The share of a task's work in its first stage, for `progress`; the
        rest is spread evenly over its follow-ups.

    Examples
    --------
    >>> def square(x, progress):
    ...     return x * x
    >>> def plus(x, y):
    ...     return x + y
    >>> then = lambda index, outcome: [(plus, (outcome, 1)), (plus, (outcome, 2))]
    >>> with results_in_stages(square, [(2,), (3,)], then) as results:
    ...     list(results)
    [(4, [5, 6]), (9, [10, 11])]
    """
    iterator = (_staged_in_workers if jobs > 1 else _staged_here)(
        function, tasks, follow_up, jobs, draws, progress, first_share)
    try:
        yield iterator
    finally:
        iterator.close()   # stops and joins the workers, if any are left


def _staged_here(function, tasks, follow_up, jobs, draws, progress, share):
    fractions = [0.0] * len(tasks)

    def show():
        if progress is not None:
            progress(fractions)

    for index, task in enumerate(tasks):
        def report(t, tf, index=index):
            fractions[index] = share * (t / tf if tf else 1.0)
            show()
        outcome = function(*task, progress=report)
        later = follow_up(index, outcome)
        values = []
        for done, (call, args) in enumerate(later):
            fractions[index] = share + (1 - share) * done / len(later)
            show()
            values.append(call(*args))
        fractions[index] = 1.0
        show()
        yield outcome, values


#: How long this process waits for a worker's news before it looks again [s].
_POLL = 0.02


def _staged_in_workers(function, tasks, follow_up, jobs, draws, progress, share):
    slots = _context().Array("d", len(tasks), lock=False)
    with _joined(_start_pool(jobs, slots, draws)) as pool:
        unblock_stop_signals()   # a signal held back during the start is raised here
        firsts = [pool.apply_async(_call, (function, index, task))
                  for index, task in enumerate(tasks)]
        outcomes, later = [None] * len(tasks), [None] * len(tasks)

        def collect():
            """Start the follow-ups of every first stage that has finished."""
            for index, job in enumerate(firsts):
                if later[index] is None and job.ready():
                    outcomes[index] = _checked(job.get())
                    later[index] = [pool.apply_async(_call_follow_up, (call, args))
                                    for call, args in follow_up(index, outcomes[index])]

        def fractions():
            shares = []
            for index, jobs_after in enumerate(later):
                if jobs_after is None:
                    shares.append(share * slots[index])
                elif jobs_after:
                    done = sum(job.ready() for job in jobs_after)
                    shares.append(share + (1 - share) * done / len(jobs_after))
                else:
                    shares.append(1.0)
            return shares

        for index in range(len(tasks)):
            while True:
                collect()
                waiting = [firsts[index]] if later[index] is None else \
                    [job for job in later[index] if not job.ready()]
                if not waiting:
                    break
                # The first stages finish first: watch the next one of those,
                # so that its follow-ups start at once.
                pending = [job for job in firsts if not job.ready()]
                (pending or waiting)[0].wait(_POLL)
                if progress is not None:
                    progress(fractions())
            yield outcomes[index], [_checked(job.get()) for job in later[index]]


def _checked(outcome):
    if isinstance(outcome, str) and outcome == _INTERRUPTED:
        raise KeyboardInterrupt
    return outcome


def _context():
    # fork: a worker starts at once, with every law registered in this
    # process (also one loaded from a student's file) and without
    # importing the package again.
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else None)


def _start_pool(processes, slots, draws):
    """A pool whose start cannot be cut in half by a stop signal.

    The signals are blocked while the workers are created (a signal in a
    fork handler would be lost); the caller unblocks them inside its
    clean-up, so that one arriving meanwhile stops the pool it now holds.
    """
    block_stop_signals()
    try:
        return _context().Pool(processes, _start_worker,
                               (slots, draws, files.current_run_token()))
    except BaseException:
        unblock_stop_signals()
        raise


def _start_worker(slots, draws, token):
    global _slots
    become_worker()
    _slots = slots
    files.set_run_token(token)
    if draws:
        import matplotlib

        matplotlib.use("Agg")


def _call(function, index, task):
    def report(t, tf):
        _slots[index] = t / tf if tf else 1.0

    try:
        outcome = function(*task, progress=report)
    except KeyboardInterrupt:
        # A worker that dies leaves its pool waiting for ever; say it instead.
        return _INTERRUPTED
    _slots[index] = 1.0
    return outcome


def _call_follow_up(function, args):
    try:
        return function(*args)
    except KeyboardInterrupt:
        return _INTERRUPTED
