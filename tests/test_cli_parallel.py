"""The commands' figures drawn in worker processes: the same files as one after another.

``simulate`` and ``analyze`` share each law's figures out between ``--jobs``
workers, also for a single law.  These tests run each command with
``--jobs 1`` (everything in this process) and ``--jobs 2`` and compare what
they wrote, file by file; and stop a run while its workers draw.
"""

import contextlib
import csv
import io
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from twolink_ctl.cli import analyze, simulate

from test_stop_signals import alive, assert_left_as_recorded, children

SHORT = ["--tf", "1", "--samples", "51"]
FAST_ANALYSIS = ["--times", "3", "--no-simulation-check"]


def run(main, *argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def contents(folder):
    """Every file but the record (whose command line differs), by name.

    ``comparison.csv`` without its wall times.
    """
    found = {p.name: p.read_bytes() for p in folder.iterdir() if p.name != "run.json"}
    if "comparison.csv" in found:
        rows = list(csv.DictReader(io.StringIO(found["comparison.csv"].decode())))
        found["comparison.csv"] = [{k: v for k, v in row.items() if k != "wall_time"}
                                   for row in rows]
    return found


def record(folder):
    data = json.loads((folder / "run.json").read_text())
    return {key: value for key, value in data.items() if key not in ("command", "results")}


def test_simulate_in_workers_writes_what_one_after_another_writes(tmp_path):
    # Two laws on two workers: each law's figures are split in two groups
    # too, as for a single law, so this covers both ways of sharing out.
    laws = ["ct", "pid"]
    law_args = [arg for law in laws for arg in ("--law", law)]
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    done = {}
    for folder, jobs in ((serial, 1), (parallel, 2)):
        done[jobs] = run(simulate.main, *law_args, *SHORT, "--jobs", jobs, "--out", folder)
    assert done[1][0] == done[2][0] == 0 and done[1][2] == done[2][2] == ""
    # The same table and count of files; the wall times may differ.
    assert [line.split()[:6] for line in done[1][1].splitlines()[2:]][:len(laws) + 2] == \
        [line.split()[:6] for line in done[2][1].splitlines()[2:]][:len(laws) + 2]
    written = contents(parallel)
    assert written.keys() == contents(serial).keys()
    assert len([name for name in written if name.endswith(".png")]) == \
        8 * len(laws) + (len(laws) > 1)
    # Figure for figure, byte for byte: the workers draw exactly the same.
    assert written == contents(serial)
    assert record(parallel) == record(serial)
    assert record(parallel)["status"] == "ok"


@pytest.mark.parametrize("options", [FAST_ANALYSIS, ["--times", "3", "--tf", "3"]],
                         ids=["without-simulation-check", "with-simulation-check"])
def test_analyze_in_workers_writes_what_one_after_another_writes(tmp_path, options):
    # With the check, one law in two workers has it made beside its figures
    # (cli.analyze.check_law), and one after another inside the analysis.
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    done = {}
    for folder, jobs in ((serial, 1), (parallel, 2)):
        done[jobs] = run(analyze.main, "--law", "pid", *options, "--jobs", jobs,
                         "--out", folder)
    assert done[1][0] == done[2][0] == 0 and done[1][2] == done[2][2] == ""
    assert done[1][1].splitlines()[:-1] == done[2][1].splitlines()[:-1]  # but the time
    written = contents(parallel)
    assert sorted(written) == ["pid_analysis.json", "pid_analysis.md", "pid_bode.png",
                               "pid_ki_sweep.png", "pid_margins.png", "pid_nyquist.png",
                               "pid_poles.png"]
    assert written == contents(serial)
    assert record(parallel) == record(serial)
    checks = written["pid_analysis.md"].decode().count("simulation, Ki = ")
    assert checks == (0 if "--no-simulation-check" in options else 2)


def test_a_simulation_check_that_fails_beside_the_figures_leaves_a_true_record(
        tmp_path, monkeypatch):
    from twolink_ctl import analysis

    def failing_check(result, tf):
        raise RuntimeError("no runs today")

    monkeypatch.setattr(analysis, "with_simulation_checks", failing_check)  # forked workers too
    status, _, stderr = run(analyze.main, "--law", "pid", "--times", "3", "--tf", "3",
                            "--jobs", 2, "--out", tmp_path)
    assert status == 1
    assert "law pid: the analysis failed: RuntimeError: no runs today" in stderr
    data = json.loads((tmp_path / "run.json").read_text())
    files = sorted(p.name for p in tmp_path.iterdir() if p.name != "run.json")
    assert files == ["pid_bode.png", "pid_margins.png", "pid_nyquist.png", "pid_poles.png"]
    assert sorted(data["analysis"]["files"]) == sorted([*files, "run.json"])
    assert data["status"] == "failed"


def test_analyze_jobs_is_checked_before_anything_is_written(tmp_path):
    status, _, stderr = run(analyze.main, "--jobs", "0", "--out", tmp_path / "out")
    assert status == 2 and "--jobs" in stderr and "Traceback" not in stderr
    assert not (tmp_path / "out").exists()


# -- a stop while the workers draw one law's figures ------------------------------------

def start(tmp_path, module, *argv):
    return subprocess.Popen([sys.executable, "-m", module, *map(str, argv), "--out", "res"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def wait_for_workers(process, count):
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        found = children(process.pid)
        if len(found) >= count:
            return found
        assert process.poll() is None, process.communicate()
        time.sleep(0.02)
    raise AssertionError("the workers never started")


@pytest.mark.skipif(os.name != "posix", reason="sends POSIX signals")
@pytest.mark.parametrize("module,argv,delay", [
    # One law: its simulation, then its figures and GIF shared between the workers.
    ("twolink_ctl.simulate", ["--law", "pid", "--tf", "3", "--animate"], 0.6),
    # One law: its analysis (about a second), then its five figures.
    ("twolink_ctl.analyze", ["--law", "pid"], 1.0),
], ids=["simulate", "analyze"])
def test_sigterm_while_the_workers_draw_leaves_no_debris_and_a_true_record(
        tmp_path, module, argv, delay):
    process = start(tmp_path, module, *argv, "--jobs", 2)
    workers = wait_for_workers(process, 2)
    time.sleep(delay)
    os.kill(process.pid, signal.SIGTERM)
    try:
        stdout, stderr = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 143, (stdout, stderr)
    assert stderr == f"python -m {module}: terminated (SIGTERM)\n"
    assert not [pid for pid in workers if alive(pid)]      # stopped and joined
    assert_left_as_recorded(tmp_path / "res", lambda record: record["files"]
                            if "files" in record else record["analysis"]["files"])
