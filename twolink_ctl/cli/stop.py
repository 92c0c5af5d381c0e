"""How a command ends: its exit statuses, the signals that stop it, :func:`run`.

Every command of the package is ``run(parser, body, argv)``.  Whatever ends
it (success, a divergence, a failed write, a solver failure, a bad option,
Ctrl-C, ``kill``, a closed terminal), the user gets at most one line about
it and one of these exit statuses:

====  =====================================================================
0     success
1     a run that failed, diverged or was stopped, or a file that could not
      be written (everything that could be computed is still written)
2     bad usage or input (nothing is written)
130   interrupted by SIGINT (Ctrl-C)
143   terminated by SIGTERM (``kill``)
129   stopped by SIGHUP (the terminal was closed)
====  =====================================================================

130, 143 and 129 are 128 plus the signal's number, what a shell reports for
a program that the signal killed.  Inside :func:`run`, each of the three
signals raises :class:`Interrupted` in the main thread, so that the same
clean-up runs for all of them: worker processes are stopped and joined,
the run's temporary files removed, its record written (see
:mod:`twolink_ctl.cli.output`).  A signal that the parent process set to be
ignored (``nohup``, a background job of a non-interactive shell) stays
ignored.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import warnings

from .._startup import restore_interrupts
from ..errors import ParameterError, SimulationError
from ..worker_signals import STOP_SIGNALS
from .console import silence_stdout

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED",
           "EXIT_TERMINATED", "EXIT_HANGUP", "STOP_SIGNALS", "UsageError",
           "Interrupted", "run", "signals_deferred", "say_error"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_INTERRUPTED = 128 + signal.SIGINT                       # 130
EXIT_TERMINATED = 128 + signal.SIGTERM                       # 143
EXIT_HANGUP = 128 + getattr(signal, "SIGHUP", 1)             # 129


_WORDS = {"SIGINT": "interrupted", "SIGTERM": "terminated (SIGTERM)",
          "SIGHUP": "stopped: the terminal hung up (SIGHUP)"}


class UsageError(Exception):
    """A problem with the command line that argparse cannot see itself."""


class Interrupted(KeyboardInterrupt):
    """A stop signal arrived; a :class:`KeyboardInterrupt` for SIGINT's sake.

    Attributes
    ----------
    signum : int
        The signal (SIGINT, SIGTERM or SIGHUP).
    exit_status : int
        ``128 + signum``.
    words : str
        What the command says about it: ``"interrupted"``, ...
    """

    def __init__(self, signum=signal.SIGINT):
        super().__init__(signum)
        self.signum = int(signum)
        self.exit_status = 128 + self.signum
        self.words = _WORDS.get(signal.Signals(self.signum).name, "stopped")


class _Signals:
    """The stop signals' handler, and whether it may raise now."""

    def __init__(self):
        self.stopping = False   # a stop is under way: later signals are ignored
        self.deferring = 0      # inside signals_deferred(): note, do not raise
        self.pending = None
        self.again = None       # a swallowed stop, sent again (_stop_again)

    def __call__(self, signum, frame):
        if self.stopping:
            return
        if self.deferring:
            self.pending = self.pending or signum
            return
        self.stopping = True
        raise Interrupted(signum)


_handler = _Signals()


@contextlib.contextmanager
def _stop_signals():
    """Within the block, each stop signal raises :class:`Interrupted` once.

    A signal whose disposition is SIG_IGN is left ignored.  The previous
    handlers are put back at the end.  Outside the main thread, where
    Python cannot install handlers, this does nothing.
    """
    global _handler
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outer, _handler = _handler, _Signals()
    previous = {}
    for signum in STOP_SIGNALS:
        current = signal.getsignal(signum)
        if current == signal.SIG_IGN:
            continue
        previous[signum] = signal.signal(signum, _handler)
    outer_hook, sys.unraisablehook = sys.unraisablehook, _stop_again(sys.unraisablehook)
    try:
        yield _handler
    finally:
        _handler.stopping = True
        if _handler.again is not None:   # the run is over: nothing left to stop
            _handler.again.cancel()
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
        sys.unraisablehook = outer_hook
        _handler = outer


def _stop_again(hook):
    """An unraisable-exception hook that does not let a stop be lost.

    A signal handler that raises while Python runs a finalizer or a weakref
    callback (matplotlib's caches drop figures all the time) has its
    exception printed and swallowed: the stop would be lost.  This hook
    keeps it quiet and sends the same signal again from another thread, so
    that it arrives once the finalizer is over.
    """
    def handle(unraisable):
        stop = unraisable.exc_value
        if not isinstance(stop, Interrupted):
            return hook(unraisable)
        _handler.stopping = False   # it stopped nothing: let it come again
        _handler.again = threading.Timer(0.01, os.kill, (os.getpid(), stop.signum))
        _handler.again.start()
        return None

    return handle


@contextlib.contextmanager
def signals_deferred():
    """Hold back stop signals while the block runs; act on them after it.

    For the few steps that must not be cut in half: writing the run's
    record, removing its temporary files, stopping worker processes.  A
    signal that arrived meanwhile raises :class:`Interrupted` at the end of
    the block (unless another exception is already on its way).
    """
    handler = _handler
    handler.deferring += 1
    try:
        yield
    finally:
        handler.deferring -= 1
    if not handler.deferring and handler.pending is not None and not handler.stopping:
        signum, handler.pending = handler.pending, None
        handler.stopping = True
        raise Interrupted(signum)


def say_error(prog, text):
    """``prog: error: text`` on stderr; silent if stderr is gone (a closed terminal)."""
    _say(f"{prog}: error: {text}")


def _say(line):
    with contextlib.suppress(OSError, ValueError):
        print(line, file=sys.stderr, flush=True)


def run(parser, body, argv=None):
    """Parse `argv` with `parser`, call ``body(args)``, and map every ending to a status.

    `body` returns an exit status, and so does this function, instead of
    raising :class:`SystemExit` (argparse's ``--help`` and usage errors
    included), so that a command can be called from Python and tests.  A
    :class:`~twolink_ctl.ParameterError` or :class:`UsageError` becomes
    ``usage: ...`` and ``prog: error: message``, exit 2; a
    :class:`~twolink_ctl.SimulationError` ``prog: error: message``, exit 1;
    a stop signal ``prog: interrupted`` (or ``terminated (SIGTERM)``, ...)
    and ``128 + signal``.  A closed standard output (piped into ``head``)
    is not an error.  No traceback reaches the user.
    """
    restore_interrupts()   # from here on, SIGINT is handled below
    with _stop_signals() as handler:
        try:
            try:
                args = parser.parse_args(argv)
                return body(args)
            finally:
                # The body has ended: a signal now would only cut the
                # message about its ending in half.
                handler.stopping = True
        except SystemExit as exit:
            return exit.code if isinstance(exit.code, int) else EXIT_USAGE
        except (ParameterError, UsageError) as err:
            with contextlib.suppress(OSError, ValueError):
                parser.print_usage(sys.stderr)
            say_error(parser.prog, err)
            return EXIT_USAGE
        except SimulationError as err:
            say_error(parser.prog, err)
            return EXIT_FAILED
        except Interrupted as stop:
            _say(f"{parser.prog}: {stop.words}")
            return stop.exit_status
        except KeyboardInterrupt:
            _say(f"{parser.prog}: interrupted")
            return EXIT_INTERRUPTED
        except BrokenPipeError:
            silence_stdout()
            return EXIT_OK



def run_quietly(build_parser, run_command, argv=None):
    """:func:`run` of a command whose Python warnings are not for the terminal.

    NumPy's and matplotlib's warnings are not for a student's terminal;
    what a user must know (the solver's advice) the command reports itself.
    """
    parser = build_parser()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run(parser, lambda args: run_command(args, parser, argv), argv)