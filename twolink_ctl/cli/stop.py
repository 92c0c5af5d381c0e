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
signals raises :class:`Interrupted` in the main thread at the command's next
step (:func:`check_stop`), so that the same clean-up runs for all of them:
worker processes are stopped and joined, the run's temporary files removed,
its record written (see :mod:`twolink_ctl.cli.output`).  A signal that the
parent process set to be ignored (``nohup``, a background job of a
non-interactive shell) stays ignored.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

from ..errors import ParameterError, SimulationError, first_line
from ..forked import STOP_SIGNALS
from .console import Console, silence_stdout

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED",
           "EXIT_TERMINATED", "EXIT_HANGUP", "STOP_SIGNALS", "UsageError",
           "Interrupted", "run", "signals_deferred", "check_stop", "stops_at_once"]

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

    ``signum`` is the signal, ``exit_status`` ``128 + signum``, ``words``
    what the command says about it (``"interrupted"``, ...).
    """

    def __init__(self, signum=signal.SIGINT):
        super().__init__(signum)
        self.signum = int(signum)
        self.exit_status = 128 + self.signum
        self.words = _WORDS.get(signal.Signals(self.signum).name, "stopped")


class _Stops:
    """The stop signals' handler: it notes the first signal, and
    :func:`check_stop` raises it at a step of the command, since an exception
    raised in a finalizer (matplotlib's caches run them all the time) is
    printed and lost; :func:`stops_at_once` lets it raise in the handler.
    """

    def __init__(self):
        self.signum = None     # the first stop signal that came
        self.raised = False    # Interrupted raised: later signals are ignored
        self.deferring = 0     # inside signals_deferred(): never raise
        self.at_once = 0       # inside stops_at_once(): raise in the handler

    def __call__(self, signum, frame):
        if self.signum is None:
            self.signum = signum
        if self.at_once:
            self.check()

    def check(self):
        if self.signum is not None and not self.raised and not self.deferring:
            self.raised = True
            raise Interrupted(self.signum)


_stops = _Stops()


@contextlib.contextmanager
def _stop_signals():
    """Within the block, the stop signals are noted by a new :class:`_Stops`.

    One set to SIG_IGN stays ignored; the previous handlers are put back
    after.  Outside the main thread (no handlers there) this does nothing.
    """
    global _stops
    if threading.current_thread() is not threading.main_thread():
        yield _stops
        return
    outer, _stops = _stops, _Stops()
    previous = {signum: signal.signal(signum, _stops) for signum in STOP_SIGNALS
                if signal.getsignal(signum) != signal.SIG_IGN}
    try:
        yield _stops
    finally:
        _stops.raised = True
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
        _stops = outer


def check_stop():
    """Raise :class:`Interrupted` if a stop signal came (once per run).

    Called between the steps of a command: the solver's progress reports,
    a pool's polls, each file written.
    """
    _stops.check()


@contextlib.contextmanager
def stops_at_once():
    """Within the block, a stop signal raises :class:`Interrupted` at once.

    For waits on other processes or machines, which have no steps of this
    process's own to check at.
    """
    _stops.at_once += 1
    try:
        _stops.check()
        yield
    finally:
        _stops.at_once -= 1


@contextlib.contextmanager
def signals_deferred():
    """Never raise for a stop signal while the block runs; act on it after it.

    For the few steps that must not be cut in half: writing the run's
    record, removing its temporary files, stopping worker processes.  A
    signal that arrived meanwhile raises :class:`Interrupted` at the end of
    the block (unless another exception is already on its way).
    """
    _stops.deferring += 1
    try:
        yield
    finally:
        _stops.deferring -= 1
    _stops.check()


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
    is not an error.  No traceback reaches the user: any other exception (a
    bug) is ``prog: error: unexpected TYPE: message``, exit 1.
    """
    console = Console(parser.prog)
    with _stop_signals() as stops:
        try:
            try:
                return body(parser.parse_args(argv))
            finally:
                # The body has ended: a signal now would only cut the
                # message about its ending in half.
                stops.raised = True
        except SystemExit as exit:
            return exit.code if isinstance(exit.code, int) else EXIT_USAGE
        except (ParameterError, UsageError) as err:
            with contextlib.suppress(OSError, ValueError):
                parser.print_usage(sys.stderr)
            console.error(err)
            return EXIT_USAGE
        except SimulationError as err:
            console.error(err)
            return EXIT_FAILED
        except KeyboardInterrupt as stop:
            console.line(f"{parser.prog}: {getattr(stop, 'words', 'interrupted')}")
            return getattr(stop, "exit_status", EXIT_INTERRUPTED)
        except BrokenPipeError:
            silence_stdout()
            return EXIT_OK
        except Exception as err:  # noqa: BLE001 - a bug still ends in one line
            console.error(f"unexpected {type(err).__name__}: {first_line(err)}")
            return EXIT_FAILED
