"""Worker processes that never outlive their command.

:func:`results_in_stages` runs a function over tasks, in this process or in
a :class:`~twolink_ctl.forked.WorkerPool`, and yields the results in the
tasks' order.  Each task's outcome (a simulation, an analysis) may be
followed by more tasks on it (its figures), which the pool starts as soon
as the outcome is in, so that every worker draws even when there is a
single law.  The workers ignore the stop signals; however the command ends
(an exception, Ctrl-C, SIGTERM, SIGHUP), they are killed and joined before
the ``with`` block is left, so no worker writes a file after the command
has gone.  The temporary files a killed worker leaves are the run's own
(:mod:`twolink_ctl.files`), which :class:`~twolink_ctl.cli.output.OutputRun`
removes.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os

from .. import files
from ..forked import WorkerPool
from .stop import check_stop

__all__ = ["results_in_stages", "default_jobs", "pool_size", "figure_count"]

_slots = None   # in a worker: the shared progress of every task

#: How long this process waits for a worker's news before it looks again [s].
_POLL = 0.02


def default_jobs():
    """Worker processes to use: one per available CPU."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def figure_count(drawn, table):
    """How many figures :mod:`twolink_ctl.plotting`'s `table` lists, 0 if none are `drawn`
    (matplotlib is then not imported)."""
    if not drawn:
        return 0
    from .. import plotting

    return len(getattr(plotting, table))


def pool_size(jobs, laws, figures, fewest_parts=2, more=0):
    """``(jobs, parts)``: worker processes for `laws` laws, and the parts each
    law's `figures` figures are drawn in (`more`: further tasks a law).

    No more workers than there is work for; each law's figures are split so
    that every worker draws even for one law, in parts small enough for the
    last ones to end together.
    """
    if jobs == 1 or (laws == 1 and not figures and not more):
        return 1, 1
    parts = min(figures, max(fewest_parts, -(-2 * jobs // laws))) if figures else 0
    return min(jobs, laws * max(1, parts + more)), max(1, parts)


@contextlib.contextmanager
def results_in_stages(function, tasks, follow_up, jobs=1, *, draws=False, progress=None,
                      first_share=0.5, reducers=None):
    """Yield ``(outcome, values)`` for each task, in order: its outcome, then more work on it.

    ``function(*task, progress=report)`` gives a task's outcome (`tasks`
    are picklable tuples; ``report(t, tf)`` tells how far it has come, at
    simulated time `t` of `tf` [s]).  ``follow_up(index, outcome)``, called
    here as soon as the outcome is in, gives the further work on it, a list
    of ``(callable, args)`` whose values, in order, are the task's `values`.
    With `jobs` above one (where forking is possible) a pool of that many
    worker processes runs every stage, a task's follow-ups starting while
    others are still in their first stage; else everything runs here, one
    task after another.  With `draws` the workers get matplotlib's
    file-only backend.  ``progress(fractions)`` gets each task's fraction
    done, of which `first_share` is its first stage, the rest spread over
    its follow-ups.  `reducers` say how objects that pickle cannot take
    travel (:class:`~twolink_ctl.forked.WorkerPool`).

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
    if jobs <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        yield _staged_here(function, tasks, follow_up, progress, first_share)
        return
    slots = multiprocessing.get_context("fork").Array("d", len(tasks), lock=False)
    with WorkerPool(jobs, _start_worker, (slots, draws, files.current_run_token()),
                    reducers) as pool:
        yield _staged_in(pool, slots, function, tasks, follow_up, progress, first_share)


def _staged_here(function, tasks, follow_up, progress, share):
    fractions = [0.0] * len(tasks)

    def show():
        check_stop()   # a stop signal is acted on here, between two steps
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


def _staged_in(pool, slots, function, tasks, follow_up, progress, share):
    firsts = [pool.submit(_first_stage, function, index, task)
              for index, task in enumerate(tasks)]
    outcomes, later = [None] * len(tasks), [None] * len(tasks)

    def collect():
        """Start the follow-ups of every first stage that has finished."""
        for index, future in enumerate(firsts):
            if later[index] is None and future.done():
                outcomes[index] = pool.result(future)
                later[index] = [pool.submit(call, *args)
                                for call, args in follow_up(index, outcomes[index])]

    def fractions():
        shares = []
        for index, after in enumerate(later):
            if after is None:
                shares.append(share * slots[index])
            else:
                done = sum(future.done() for future in after)
                shares.append(share + (1 - share) * done / len(after) if after else 1.0)
        return shares

    for index in range(len(tasks)):
        while True:
            check_stop()
            collect()
            waiting = [firsts[index]] if later[index] is None else \
                [future for future in later[index] if not future.done()]
            if not waiting:
                break
            # The first stages finish first: watch them, so that their
            # follow-ups start at once.
            pending = [future for future in firsts if not future.done()]
            concurrent.futures.wait(pending or waiting, _POLL,
                                    concurrent.futures.FIRST_COMPLETED)
            if progress is not None:
                progress(fractions())
        yield outcomes[index], [pool.result(future) for future in later[index]]


def _start_worker(slots, draws, token):
    global _slots
    _slots = slots
    files.set_run_token(token)
    if draws:
        import matplotlib

        matplotlib.use("Agg")


def _first_stage(function, index, task):
    def report(t, tf):
        _slots[index] = t / tf if tf else 1.0

    outcome = function(*task, progress=report)
    _slots[index] = 1.0
    return outcome
