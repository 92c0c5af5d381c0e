"""The package's commands, as a process sees them before they run."""

import os
import signal
import sys
import threading


def command_name():
    """``"python -m twolink_ctl.X"`` or ``"twolink-X"`` if that is how this process
    started, else None."""
    argv = list(getattr(sys, "orig_argv", ()))
    module = argv[argv.index("-m") + 1] if "-m" in argv[:-1] else ""
    script = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    return (f"python -m {module}" if module.startswith("twolink_ctl.")
            else script if script.startswith("twolink-") else None)


def interrupt_quietly_while_starting():
    """In a command process, until the command's own handling takes over
    (:func:`twolink_ctl.cli.stop.run`): SIGINT prints one line and exits 130.

    Nothing is written before then, so nothing is left to clean up.  A
    SIGINT the parent set to be ignored stays ignored.
    """
    name = command_name()
    if name is None or signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        return

    def interrupted(signum, frame):
        os.write(2, f"{name}: interrupted\n".encode())
        os._exit(130)

    if threading.current_thread() is threading.main_thread():  # where handlers may be set
        signal.signal(signal.SIGINT, interrupted)
