"""Ctrl-C while a command of this package is still starting up.

Importing the package (and with it python-control, SciPy and NumPy) takes
about a second.  A Ctrl-C in that second would otherwise end the command
with a Python traceback; the commands promise one line and exit status 130.
The package calls :func:`quiet_interrupts` before its imports, and
:func:`twolink_ctl.cli.stop.run` calls :func:`restore_interrupts` just
before its own handling of the stop signals takes over.  Both do nothing
unless this process was started as one of the package's commands, so
importing twolink_ctl from Python never changes how Ctrl-C behaves; nor
when the parent process set SIGINT to be ignored (a background job of a
non-interactive shell), which a command respects from its first moment.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

_previous = None


def _command_name():
    """``"python -m twolink_ctl.X"`` or ``"twolink-X"`` if that is how we started."""
    argv = list(getattr(sys, "orig_argv", ()))
    if "-m" in argv[:-1]:
        module = argv[argv.index("-m") + 1]
        if module.startswith("twolink_ctl."):
            return f"python -m {module}"
    script = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    return script if script.startswith("twolink-") else None


def _interrupted(name):
    def handler(signum, frame):
        # An exception raised here can be lost: where the interrupt lands
        # while Python runs a finalizer or a weakref callback (the imports
        # collect garbage), it is swallowed and the command goes on.  Nothing
        # is written yet and nothing is to be cleaned up: end at once.
        with contextlib.suppress(OSError, ValueError):
            print(f"{name}: interrupted", file=sys.stderr, flush=True)
        os._exit(130)
    return handler


def quiet_interrupts():
    """While starting a command: Ctrl-C prints one line and exits 130."""
    global _previous
    name = _command_name()
    if name is None or threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        return
    _previous = signal.signal(signal.SIGINT, _interrupted(name))


def restore_interrupts():
    """Put back the handler :func:`quiet_interrupts` replaced."""
    global _previous
    if _previous is not None:
        signal.signal(signal.SIGINT, _previous)
        _previous = None
