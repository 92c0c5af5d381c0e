import contextlib
import importlib
import io
import os
import signal

os.environ.setdefault("MPLBACKEND", "Agg")

# A background job of a non-interactive shell (nohup, `cmd &`) starts with
# SIGINT (and SIGHUP) ignored, and the commands the tests start would
# inherit that and, rightly, keep ignoring them.  The signal tests need what
# a terminal gives: Python's own Ctrl-C handler (which children do not
# inherit: they start with the default) and the default SIGHUP.
signal.signal(signal.SIGINT, signal.default_int_handler)
if hasattr(signal, "SIGHUP"):
    signal.signal(signal.SIGHUP, signal.SIG_DFL)

import pytest

import twolink_ctl as tc

#: Every registered law: a law added to the registry is tested without editing a list.
LAW_NAMES = tuple(tc.LAWS)


class _DefaultRuns(dict):
    """``runs[law]``: the law's run on the default scenario, made when first
    asked for; iterating gives every law's."""

    def __missing__(self, law):
        if law not in LAW_NAMES:
            raise KeyError(law)
        self[law] = tc.simulate(law)
        return self[law]

    def _all(self):
        for law in LAW_NAMES:
            self[law]
        return self

    def __iter__(self):
        return dict.__iter__(self._all())

    def __len__(self):
        return dict.__len__(self._all())

    def keys(self):
        return dict.keys(self._all())

    def values(self):
        return dict.values(self._all())

    def items(self):
        return dict.items(self._all())


@pytest.fixture(scope="session")
def default_results():
    """Each law simulated once on the default scenario, when a test first
    asks for it (shared; 0.2 s to 1 s each): a module that reads two laws'
    runs does not make all seven."""
    return _DefaultRuns()


@pytest.fixture
def rng():
    import numpy as np

    return np.random.default_rng(20261213)


def run_command(command, *argv):
    """``python -m twolink_ctl.COMMAND ARGV`` as its ``main(argv)`` in this process:
    ``(status, stdout, stderr)``.

    For tests of what a command prints, writes and exits with; what only a
    process of its own shows (signals, the entry point, a fresh import) is
    tested on one.  The stop signals' handlers and the working folder, which
    a command may change, are put back, whatever happens.
    """
    main = importlib.import_module(f"twolink_ctl.cli.{command}").main
    stops = [s for s in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, s)]
    handlers = {name: signal.getsignal(getattr(signal, name)) for name in stops}
    folder = os.getcwd()
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = main([str(a) for a in argv])
            except SystemExit as exit:
                status = exit.code
    finally:
        os.chdir(folder)
        for name, handler in handlers.items():
            if signal.getsignal(getattr(signal, name)) is not handler:
                signal.signal(getattr(signal, name), handler)
    return status, out.getvalue(), err.getvalue()
