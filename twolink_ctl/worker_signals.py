"""The signals that stop a command, and how its worker processes treat them.

A worker forked from a command (the command line's drawing pool,
:mod:`twolink_ctl.forked` for sweeps) must not run the handlers it takes
over from its parent: stopping is the parent's job.  It ignores SIGINT (a
Ctrl-C on a terminal reaches every process of the group) and SIGHUP, and
dies at once of SIGTERM, which is how its parent stops it.  The signals
are blocked while the workers are forked, so that none arrives in a child
before it has set them (:func:`block_stop_signals`, :func:`become_worker`).
"""

from __future__ import annotations

import contextlib
import signal

__all__ = ["STOP_SIGNALS", "block_stop_signals", "unblock_stop_signals",
           "stop_signals_blocked", "become_worker"]

#: The signals that stop a command (SIGHUP where the platform has it).
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                     if hasattr(signal, name))


def block_stop_signals():
    """Hold the stop signals back in this thread (where the platform can)."""
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)


def unblock_stop_signals():
    """Deliver the stop signals again; one held back arrives now."""
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


@contextlib.contextmanager
def stop_signals_blocked():
    """The stop signals held back for the block, as they were after it."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def become_worker():
    """In a new worker: ignore SIGINT and SIGHUP, die of SIGTERM, then unblock them."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_DFL if signum == signal.SIGTERM else signal.SIG_IGN)
    unblock_stop_signals()
