"""Signals that end a command, sent to the real entry point (issue 11, items 1, 4, 17).

Each test starts ``python -m twolink_ctl.simulate`` as a subprocess, waits
until its run is under way (the table's heading is printed), sends a signal
and checks what is left: the exit status, one line on stderr, no worker
process alive, no temporary or lock file, nothing written after the exit,
and a record that tells the truth.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(os.name != "posix", reason="sends POSIX signals")

PROG = "python -m twolink_ctl.simulate"


def start(tmp_path, *argv, ignore_sigint=False):
    """The command in `tmp_path`, in a session of its own (like a terminal's job)."""
    def prepare():
        if ignore_sigint:   # what a non-interactive shell does for `cmd &`
            signal.signal(signal.SIGINT, signal.SIG_IGN)

    return subprocess.Popen([sys.executable, "-m", "twolink_ctl.simulate",
                             *map(str, argv), "--out", "res"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, preexec_fn=prepare)


def wait_until_under_way(process):
    """Read stdout up to the table's heading: the laws are being simulated."""
    deadline = time.monotonic() + 60
    lines = []
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        lines.append(line)
        if line.startswith("law ") or not line:
            return lines
    raise AssertionError("the run never got under way")


def children(pid):
    """The process ids whose parent is `pid`."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def snapshot(folder):
    return {p.name: p.stat().st_mtime_ns for p in folder.iterdir()} if folder.exists() else {}


def stop(process, signum, group):
    """Send `signum` (to the whole process group, as a terminal does, if `group`)."""
    if group:
        os.killpg(process.pid, signum)
    else:
        process.send_signal(signum)
    try:
        stdout, stderr = process.communicate(timeout=60)
    finally:
        process.kill()
    return process.returncode, stdout, stderr


@pytest.mark.parametrize("signum,jobs,group", [
    (signal.SIGTERM, 2, False),   # item 1: `kill PID` while two workers write figures
    (signal.SIGTERM, 1, False),   # item 4: one law after another, in this process
    (signal.SIGHUP, 2, True),     # the terminal closes: the whole group gets it
    (signal.SIGTERM, 2, True),    # the whole group: the workers die at once
], ids=["SIGTERM-workers", "SIGTERM-jobs-1", "SIGHUP-workers", "SIGTERM-group"])
def test_a_signal_stops_the_run_cleanly(tmp_path, signum, jobs, group):
    # (SIGINT, a Ctrl-C, is test_cli_simulate's
    # test_entry_point_ctrl_c_prints_one_line_and_exits_130.)
    status, words = {signal.SIGTERM: (143, "terminated (SIGTERM)"),
                     signal.SIGHUP: (129, "stopped: the terminal hung up (SIGHUP)")}[signum]
    # Figures make each law's files take a while: the signal comes while
    # files are being written.
    process = start(tmp_path, "--tf", "2", "--samples", "101", "--jobs", jobs)
    wait_until_under_way(process)
    time.sleep(0.8)
    workers = children(process.pid)
    assert len(workers) == (jobs if jobs > 1 else 0)
    returncode, stdout, stderr = stop(process, signum, group)

    assert returncode == status
    assert stderr == f"{PROG}: {words}\n"          # one line; no BrokenPipeError
    assert not [pid for pid in workers if alive(pid)]   # stopped and joined
    assert_left_as_recorded(tmp_path / "res")


def assert_left_as_recorded(out, files=lambda record: record["files"]):
    """What a stopped command left in `out`: nothing written after its exit, no
    temporary file, and a record of an interrupted run that lists exactly the
    files there (`files` finds the list in the record)."""
    left = snapshot(out)
    time.sleep(0.5)
    assert snapshot(out) == left                     # nothing written after the exit
    assert not [name for name in left if name.endswith(".part") or name.startswith(".")]
    if left:   # some files were written: the record lists exactly them
        record = json.loads((out / "run.json").read_text())
        assert record["status"] == "interrupted"
        assert sorted(files(record)) == sorted(left)


def test_an_inherited_ignored_sigint_stays_ignored(tmp_path):
    """Item 17: a background job of a non-interactive shell ignores Ctrl-C, also while starting."""
    process = start(tmp_path, "--law", "ct", "--tf", "1", "--samples", "101", "--no-plots",
                    ignore_sigint=True)
    time.sleep(0.4)                      # still importing the package
    os.killpg(process.pid, signal.SIGINT)
    wait_until_under_way(process)
    os.killpg(process.pid, signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert (process.returncode, stderr) == (0, "")
    assert "wrote 2 files" in stdout
    assert json.loads((tmp_path / "res" / "run.json").read_text())["status"] == "ok"


def test_a_signal_that_lands_in_a_finalizer_still_stops_the_run():
    """A stop that lands in a finalizer (matplotlib drops figures all the time)
    is not lost, nor printed: the command acts on it at its next step."""
    import argparse
    import contextlib
    import io

    from twolink_ctl.cli.stop import check_stop, run

    class SignalsItselfWhenCollected:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):   # the handler runs here, inside __del__
                pass

    def body(args):
        SignalsItselfWhenCollected()    # collected at once: the signal lands in __del__
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            time.sleep(0.01)
            check_stop()   # a step of the command
        return 0

    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        status = run(argparse.ArgumentParser(prog="prog"), body, [])
    assert status == 143
    assert "Exception ignored" not in stderr.getvalue()
    assert stderr.getvalue() == "prog: terminated (SIGTERM)\n"
