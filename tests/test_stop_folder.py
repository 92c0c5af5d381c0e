"""A run's folder: its lock, its temporary files, its record, full disks (issue 11).

In-process runs of ``main`` (fast); full disks are small ``tmpfs`` mounts
where the test may mount one (root on Linux), else a writer that fails.
"""

import contextlib
import errno
import fcntl
import io
import json
import os
import subprocess
from pathlib import Path

import pytest

from twolink_ctl import files, simulation
from twolink_ctl.cli import output
from twolink_ctl.cli import simulate as simulate_command
from twolink_ctl.cli.simulate import main as simulate_main
from twolink_ctl.cli.analyze import main as analyze_main

PROG = "python -m twolink_ctl.simulate"
QUICK = ["--tf", "0.5", "--samples", "26", "--no-plots"]


def run(main, *argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def names(folder):
    return sorted(p.name for p in Path(folder).iterdir())


# -- item 6: one run at a time ----------------------------------------------------------

def test_a_busy_folder_is_refused_in_one_line_and_nothing_is_written(tmp_path):
    (tmp_path / "run.json").write_text("the other run's record")
    lock = tmp_path / output.LOCK_NAME
    with open(lock, "w") as holder:   # another run holds the folder
        fcntl.flock(holder, fcntl.LOCK_EX)
        holder.write(json.dumps({"pid": 4242, "started": "2026-12-13 10:00:00"}))
        holder.flush()
        before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
        status, stdout, stderr = run(simulate_main, "--law", "ct", *QUICK, "--out", tmp_path)
        after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert status == 2 and stdout == ""
    assert stderr.splitlines()[-1] == (
        f"{PROG}: error: output folder '{tmp_path}' is in use by another run (process "
        "4242 since 2026-12-13 10:00:00); wait for it to finish or choose another --out")
    assert after == before


def test_a_stale_lock_is_taken_over_and_its_temporary_files_removed(tmp_path):
    """Items 4 and 6: a run killed outright (SIGKILL) left its lock and a .part file."""
    dead = "999999-deadbeef"
    (tmp_path / output.LOCK_NAME).write_text(json.dumps({"pid": 999999, "token": dead}))
    (tmp_path / f".ct_phase.png.{dead}.part").write_text("half a figure")
    foreign = tmp_path / ".ct.csv.4242-0badf00d.part"   # not that run's: left alone
    foreign.write_text("someone else's")
    status, _, stderr = run(simulate_main, "--law", "ct", *QUICK, "--out", tmp_path)
    assert status == 0
    assert stderr == (f"{PROG}: warning: output folder {tmp_path} was left locked by "
                      "process 999999, which is gone; taking it over (removed its 1 "
                      "temporary file)\n")
    assert names(tmp_path) == [foreign.name, "ct.csv", "run.json"]


# -- items 5 and 7: only the run's own temporaries; a true record ------------------------

def test_ctrl_c_removes_only_the_runs_own_temporary_files(tmp_path, monkeypatch):
    foreign = tmp_path / ".ct.csv.4242-0badf00d.part"
    foreign.write_text("a concurrent writer's")

    def killed_while_writing(law, scenario, out, options, progress=None):
        # What a worker stopped in the middle of a file leaves behind.
        (out / f".ct_phase.png.{files.current_run_token()}.part").write_text("half")
        raise KeyboardInterrupt

    monkeypatch.setattr(simulate_command, "simulate_law", killed_while_writing)
    status, _, stderr = run(simulate_main, "--law", "ct", *QUICK, "--out", tmp_path)
    assert (status, stderr) == (130, f"{PROG}: interrupted\n")
    assert names(tmp_path) == [foreign.name, "run.json"]
    assert foreign.read_text() == "a concurrent writer's"


def test_a_stopped_run_replaces_the_previous_record_with_its_own(tmp_path, monkeypatch):
    assert run(simulate_main, "--law", "ct", *QUICK, "--out", tmp_path)[0] == 0
    complete = (tmp_path / "run.json").read_bytes()
    real = simulation.simulate

    def interrupted_at(name):
        def simulate(law, scenario=None, **kwargs):
            if law.name == name:
                raise KeyboardInterrupt
            return real(law, scenario, **kwargs)
        return simulate

    # Stopped before any law finished: the record says so (the old run's
    # files are still there, but are not this run's).
    monkeypatch.setattr(simulation, "simulate", interrupted_at("ct"))
    assert run(simulate_main, "--law", "ct", "--kp", "64", *QUICK, "--out", tmp_path)[0] == 130
    record = json.loads((tmp_path / "run.json").read_text())
    assert (tmp_path / "run.json").read_bytes() != complete
    assert record["status"] == "interrupted" and record["files"] == ["run.json"]

    # Stopped after one law: the record says so, and describes this run.
    monkeypatch.setattr(simulation, "simulate", interrupted_at("pid"))
    status, _, _ = run(simulate_main, "--law", "ct", "--law", "pid", "--kp", "64", *QUICK,
                       "--jobs", "1", "--out", tmp_path)
    record = json.loads((tmp_path / "run.json").read_text())
    assert status == 130
    assert record["status"] == "interrupted" and record["scenario"]["gains"]["kp"] == 64.0
    assert record["outcomes"] == {"ct": {"status": "ok", "reason": None}}
    assert record["files"] == ["ct.csv", "run.json"]


def test_a_record_that_cannot_be_written_keeps_the_previous_one(tmp_path, monkeypatch):
    assert run(simulate_main, "--law", "ct", *QUICK, "--out", tmp_path)[0] == 0
    complete = (tmp_path / "run.json").read_bytes()
    real = files.atomic_writer

    @contextlib.contextmanager
    def disk_full_for_the_record(path, *args, **kwargs):
        if Path(path).name == "run.json":
            raise OSError(errno.ENOSPC, "No space left on device")
        with real(path, *args, **kwargs) as stream:
            yield stream

    monkeypatch.setattr(files, "atomic_writer", disk_full_for_the_record)
    status, _, stderr = run(simulate_main, "--law", "ct", "--kp", "64", *QUICK,
                            "--out", tmp_path)
    assert status == 1
    assert stderr == (f"{PROG}: error: cannot write {tmp_path / 'run.json'}: "
                      "No space left on device\n")
    assert (tmp_path / "run.json").read_bytes() == complete
    assert names(tmp_path) == ["ct.csv", "run.json"]


def test_a_closed_standard_output_does_not_stop_the_run(tmp_path):
    """``... | head -1``: the reader went away; the files are still written."""
    class GoneReader(io.TextIOBase):
        def write(self, text):
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")

    err = io.StringIO()
    with contextlib.redirect_stdout(GoneReader()), contextlib.redirect_stderr(err):
        status = simulate_main(["--law", "ct", "--law", "pd", *QUICK, "--out", str(tmp_path)])
    assert (status, err.getvalue()) == (0, "")
    assert names(tmp_path) == ["comparison.csv", "ct.csv", "pd.csv", "run.json"]


# -- items 2 and 19: full disks, no inodes -------------------------------------------------

@contextlib.contextmanager
def tmpfs(folder, **options):
    """A small tmpfs at `folder`, or skip the test where none can be mounted."""
    folder.mkdir()
    text = ",".join(f"{key}={value}" for key, value in options.items())
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", text, "tmpfs", str(folder)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip() or 'not root'}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def fill(folder, leave=0):
    """Fill the file system of `folder`, but for `leave` bytes."""
    filler = folder / "filler"
    with open(filler, "wb", buffering=0) as stream:
        with contextlib.suppress(OSError):
            while True:
                stream.write(b"\0" * 4096)
    if leave:
        os.truncate(filler, max(filler.stat().st_size - leave, 0))


def test_an_already_full_disk_is_found_before_the_run(tmp_path):
    """Item 2: the issue's case, a disk full from the start: one line, nothing written."""
    with tmpfs(tmp_path / "disk", size="64k") as disk:
        fill(disk)
        status, stdout, stderr = run(simulate_main, "--law", "ct", *QUICK,
                                     "--out", disk / "res")
        left = names(disk)
    assert status == 2 and stdout == ""
    assert stderr.splitlines()[-1] == (f"{PROG}: error: cannot write to output folder "
                                       f"'{disk / 'res'}': No space left on device")
    assert left == ["filler"]   # not even the folder it would have made


def test_a_disk_that_fills_up_is_one_line_per_file_and_exit_1(tmp_path):
    """Item 2: room for the CSV and the record, not for the figures."""
    with tmpfs(tmp_path / "disk", size="96k") as disk:
        fill(disk, leave=24 * 1024)
        status, _, stderr = run(simulate_main, "--law", "ct", "--tf", "0.5", "--samples",
                                "26", "--out", disk / "res")
        left = names(disk / "res")
        record = json.loads((disk / "res" / "run.json").read_text())
    lines = stderr.splitlines()
    assert status == 1 and "Traceback" not in stderr
    assert len(lines) == 8   # the eight figures, one line each
    assert all(line.startswith(f"{PROG}: error: law ct: cannot write {disk / 'res'}") and
               line.endswith(".png: No space left on device") for line in lines)
    assert left == ["ct.csv", "run.json"]   # no half files, no temporary files, no lock
    assert record["status"] == "failed" and record["files"] == left


def test_analyze_on_a_disk_that_fills_up_is_one_line_and_exit_1(tmp_path):
    with tmpfs(tmp_path / "disk", size="96k") as disk:
        fill(disk, leave=24 * 1024)
        status, _, stderr = run(analyze_main, "--law", "ct", "--times", "2",
                                "--no-simulation-check", "--out", disk / "res")
        left = names(disk / "res")
    errors = [line for line in stderr.splitlines() if ": error: " in line]
    assert status == 1 and "Traceback" not in stderr
    assert errors and all(line.endswith("No space left on device") for line in errors)
    assert not [name for name in left if name.startswith(".")]
    assert "run.json" in left and "ct_analysis.json" in left


def test_analyze_writes_the_rest_when_one_file_is_in_the_way(tmp_path):
    (tmp_path / "ct_analysis.md").mkdir()   # a folder where the report should go
    status, _, stderr = run(analyze_main, "--law", "ct", "--times", "2",
                            "--no-simulation-check", "--no-plots", "--out", tmp_path)
    assert status == 1
    assert stderr == ("python -m twolink_ctl.analyze: error: cannot write "
                      f"{tmp_path / 'ct_analysis.md'}: Is a directory\n")
    assert names(tmp_path) == ["ct_analysis.json", "ct_analysis.md", "run.json"]
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "failed"
    assert record["analysis"]["files"] == ["ct_analysis.json", "run.json"]


@pytest.mark.parametrize("inodes", [3, 4], ids=["mkdir-fails", "probe-fails"])
def test_an_exit_2_leaves_no_empty_folders_behind(tmp_path, inodes):
    """Item 19: no free inodes for a/b/c (or for the probe inside it)."""
    with tmpfs(tmp_path / "disk", size="1m", nr_inodes=inodes) as disk:
        status, stdout, stderr = run(simulate_main, "--law", "ct", *QUICK,
                                     "--out", disk / "a" / "b" / "c")
        left = names(disk)
    assert status == 2 and stdout == ""
    assert "cannot write to output folder" in stderr and "No space left" in stderr
    assert left == []


def test_the_record_stays_valid_json_whatever_a_run_measured(tmp_path):
    import twolink_ctl as tc

    details = lambda names, status: {"results": [{"max_error": float("inf"),  # noqa: E731
                                                  "rms_error": float("nan")}], "files": names}
    with output.OutputRun(tmp_path, tc.Scenario(), ["ct"], ["test"], details) as out:
        out.outcome("ct", "diverged", "a value became infinite or NaN")
        assert out.finish() == "diverged"

    def refuse(name):
        raise AssertionError(f"bare {name} in run.json")

    record = json.loads((tmp_path / "run.json").read_text(), parse_constant=refuse)
    assert record["results"] == [{"max_error": "inf", "rms_error": "nan"}]
    assert record["status"] == "diverged" and names(tmp_path) == ["run.json"]
