"""Scripts run as a user runs them, in a child forked from the test process.

A child starts with the package already imported, which is what a fresh
interpreter spends most of a short script on.  It runs the script as
``__main__``, with its own ``sys.argv``, working folder and standard
streams (written to files), the script's folder first on ``sys.path``,
and matplotlib headless, as ``MPLBACKEND=Agg python SCRIPT ARGS`` would.
"""

import os
import runpy
import signal
import sys
import time
import traceback

__all__ = ["start", "exit_status", "stop"]


def start(script, argv, cwd, stdout, stderr):
    """Run `script` with `argv` in `cwd`, its output in files `stdout` and
    `stderr`, in a forked child; returns the child's pid."""
    streams = [open(stdout, "w"), open(stderr, "w")]
    pid = os.fork()
    if pid:
        for stream in streams:
            stream.close()
        return pid
    code = 1
    try:
        for fd, stream in zip((1, 2), streams):
            os.dup2(stream.fileno(), fd)
        sys.stdout = open(1, "w", closefd=False)
        sys.stderr = open(2, "w", closefd=False)
        import matplotlib

        matplotlib.use("Agg")
        os.chdir(cwd)
        sys.argv = [str(script), *map(str, argv)]
        sys.path.insert(0, os.path.dirname(os.path.abspath(script)))
        runpy.run_path(str(script), run_name="__main__")
        code = 0
    except SystemExit as stop_:
        code = stop_.code if isinstance(stop_.code, int) else int(stop_.code is not None)
    except BaseException:  # noqa: BLE001 - the test reads it from the child's stderr
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def exit_status(pid, timeout):
    """The exit status of child `pid` (negative: killed by that signal); it is
    killed once `timeout` seconds have passed."""
    deadline = time.monotonic() + timeout
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        if time.monotonic() > deadline:
            stop(pid)
        time.sleep(0.02)


def stop(pid):
    """Kill child `pid` (if it still runs); reap it with :func:`exit_status`."""
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
