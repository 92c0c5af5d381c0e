"""``python -m twolink_ctl.sweep``: files, numbers, bad input, Ctrl-C.

Sweeps are tiny (a few points of 1 s runs): the command is under test, the
sweep itself in test_sweep.py.  Most runs call ``main([...])`` in-process
with ``--jobs 1``; the signal tests start the real entry point with worker
processes.
"""

import contextlib
import csv
import io
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

import twolink_ctl as tc
from twolink_ctl.cli.sweep import main, parse_values

from test_stop_signals import alive, children

PROG = "python -m twolink_ctl.sweep"
SHORT = ["--tf", "1", "--samples", "51"]


def run_main(*argv):
    """``main(argv)`` with its output captured: (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def read_rows(path):
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "results"
    status, stdout, stderr = run_main("--law", "pid", "--ki", "0,1000", "--m2", "1,1.5",
                                      *SHORT, "--jobs", "1", "--out", out)
    return {"status": status, "stdout": stdout, "stderr": stderr, "out": out}


# -- a real sweep --------------------------------------------------------------------

def test_a_small_sweep_writes_its_three_files(small_sweep):
    assert small_sweep["status"] == 0, small_sweep["stderr"]
    assert small_sweep["stderr"] == ""
    out = small_sweep["out"]
    assert {p.name for p in out.iterdir()} == {"sweep.csv", "sweep.png", "run.json"}
    assert (out / "sweep.png").read_bytes()[:4] == b"\x89PNG"


def test_the_csv_holds_the_library_sweep(small_sweep):
    rows = read_rows(small_sweep["out"] / "sweep.csv")
    scenario = tc.Scenario().replace(tf=1.0, samples=51)
    expected = tc.sweep("pid", {"ki": [0.0, 1000.0], "m2": [1.0, 1.5]}, scenario, n_jobs=1)
    assert list(rows[0]) == list(expected.columns)
    assert len(rows) == 4
    for row, want in zip(rows, expected.rows):
        for name, value in want.items():
            if name == "wall_time":
                continue
            if isinstance(value, bool) or isinstance(value, str):
                assert row[name] == str(value), name
            elif isinstance(value, float) and math.isnan(value):
                assert row[name] == "nan", name
            else:
                assert float(row[name]) == value, name    # full precision


def test_run_json_records_the_sweep(small_sweep):
    record = json.loads((small_sweep["out"] / "run.json").read_text())
    assert record["status"] == "ok" and record["laws"] == ["pid"]
    assert record["command"][:3] == ["python", "-m", "twolink_ctl.sweep"]
    sweep = record["sweep"]
    assert sweep["grid"] == {"ki": [0.0, 1000.0], "m2": [1.0, 1.5]}
    assert sweep["points"] == 4 and sweep["statuses"] == {"ok": 4}
    assert sweep["backend"] == "sequential" and sweep["jobs"] == 1   # --jobs 1
    assert sweep["metric"] == "max_error_last_half"
    assert sorted(record["files"]) == ["run.json", "sweep.csv", "sweep.png"]
    assert tc.Scenario.from_dict(record["scenario"]) == \
        tc.Scenario().replace(tf=1.0, samples=51)


def test_the_table_and_the_summary(small_sweep):
    lines = small_sweep["stdout"].splitlines()
    assert lines[0].startswith("sweep: law pid, 4 points (ki 0 to 1000, 2 values, "
                               "m2 1 to 1.5, 2 values), one after another")
    rows = [line.split() for line in lines if line.split()[-1:] == ["ok"]]
    assert [row[:2] for row in rows] == [["0", "1"], ["0", "1.5"], ["1000", "1"],
                                         ["1000", "1.5"]]
    assert any(line.startswith("4 points: 4 ok; smallest max_error_last_half")
               for line in lines)
    assert lines[-1].startswith("wrote 3 files to ")


def test_the_figure_draws_the_metric_and_marks_the_diverged_points():
    from twolink_ctl.plotting.sweep import sweep_figure

    scenario = tc.Scenario().replace(tf=1.0, samples=51)
    result = tc.sweep("pid", {"ki": [0.0, 1e5, 2e5]}, scenario, n_jobs=1)
    assert result.column("diverged").tolist() == [False, True, True]
    fig = sweep_figure(result)
    (ax,) = fig.axes
    line, marks = ax.lines[:2]
    assert line.get_xdata().tolist() == [0.0, 1e5, 2e5]
    assert line.get_ydata().tolist() == result.column("max_error_last_half").tolist()
    assert marks.get_xdata().tolist() == [1e5, 2e5]
    assert ax.get_yscale() == "log"      # the diverged errors are decades larger
    assert "Ki" in ax.get_xlabel() and "[rad]" in ax.get_ylabel()
    labels = ax.get_legend_handles_labels()[1]
    assert any("diverged" in label for label in labels)
    assert any("Routh-Hurwitz" in label for label in labels)


def test_no_plots_and_analysis_columns(tmp_path):
    out = tmp_path / "res"
    status, _, stderr = run_main("--law", "pid", "--kp", "100,200", *SHORT, "--analyze",
                                 "--no-plots", "--jobs", "1", "--out", out)
    assert status == 0, stderr
    assert {p.name for p in out.iterdir()} == {"sweep.csv", "run.json"}
    rows = read_rows(out / "sweep.csv")
    assert [float(r["ki_limit"]) for r in rows] == pytest.approx([2000.0, 4000.0], rel=1e-5)


# -- values ------------------------------------------------------------------------------

def test_range_and_list_syntax():
    assert parse_values("0:2500:26")[:3] == (0.0, 100.0, 200.0)
    assert len(parse_values("0:2500:26")) == 26 and parse_values("0:2500:26")[-1] == 2500.0
    assert parse_values("5:5:1") == (5.0,)
    assert parse_values("2:1:3") == (2.0, 1.5, 1.0)
    assert parse_values(" 1e3 ") == (1000.0,)
    assert parse_values("100,200,500") == (100.0, 200.0, 500.0)


# -- bad input: one line, exit 2, nothing written -------------------------------------------

def _free_port():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


BAD_INPUT = [
    (["--ki", "5:1:0"], "is an empty range: COUNT must be at least 1"),
    (["--ki", ""], "no values (an empty range)"),
    (["--ki", "0:2500"], "a range is START:STOP:COUNT"),
    (["--ki", "0:2500:x"], "COUNT of START:STOP:COUNT is a whole number"),
    (["--ki", "a,b"], "not a number: 'a'"),
    (["--ki", "1,,2"], "an empty entry"),
    (["--ki", "0:inf:3"], "not a finite number"),
    (["--kii", "0:1:3"], "unknown option --kii (did you mean '--ki'?)"),
    (["--modle-m2", "1,2"], "did you mean '--model-m2'"),
    ([], "give at least one parameter to sweep"),
    (["--ki", "1,2", "--ki", "3"], "given twice"),
    (["--m2=-1,1"], "m2"),
    (["--ki", "1e12"], "ki"),
    (["--law", "pidd", "--ki", "1"], "unknown control law 'pidd'"),
    (["--ki", "1", "--metric", "max_eror"], "did you mean 'max_error'"),
    (["--ki", "1", "--metric", "ki_limit"], "--metric ki_limit needs --analyze"),
    (["--ki", "1", "--jobs", "0"], "--jobs"),
    (["--ki", "1", "--dask", " "], "--dask needs the address"),
    (["--ki", "1", "--dask", "tcp://127.0.0.1:PORT", "--dask-timeout", "1"],
     "no Dask scheduler answers there"),
]


@pytest.mark.parametrize("argv,words", BAD_INPUT, ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(argv, words, tmp_path):
    argv = [word.replace("PORT", str(_free_port())) for word in argv]
    out = tmp_path / "new" / "res"
    status, stdout, stderr = run_main(*argv, *SHORT, "--out", out)
    assert status == 2, (stdout, stderr)
    lines = stderr.splitlines()
    assert lines[-1].startswith(f"{PROG}: error: ") and words in lines[-1], stderr
    assert len(lines) <= 2 and lines[0].startswith("usage:")   # usage, then the error
    assert "Traceback" not in stderr and stdout == ""
    assert not (tmp_path / "new").exists()


def test_dask_without_dask_installed(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    status, _, stderr = run_main("--ki", "1", "--dask", "tcp://127.0.0.1:1", *SHORT,
                                 "--out", tmp_path / "res")
    assert status == 2 and "pip install 'twolink_ctl[dask]'" in stderr
    assert not (tmp_path / "res").exists()


# -- signals: workers stopped, no debris ---------------------------------------------------

def _environment():
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)   # the command chooses a headless backend itself
    return env


def _workers_of(pid):
    """The child processes of `pid` but the standard library's resource tracker."""
    found = []
    for child in children(pid):
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes()
        except OSError:
            continue
        if b"resource_tracker" not in command:
            found.append(child)
    return found


def _stop_under_way(tmp_path, signum, group):
    """Start a sweep in 2 worker processes (one run a point), send `signum` once they run.

    `group`: to the whole process group (a Ctrl-C on a terminal), else to
    the command's process alone (``kill``).  Returns the return code,
    stderr and the worker processes seen before the signal.
    """
    command = [sys.executable, "-m", "twolink_ctl.sweep", "--law", "pid",
               "--ki", "0:1900:20", "--no-batch", "--jobs", "2", "--out", "res"]
    process = subprocess.Popen(command, cwd=tmp_path, env=_environment(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        assert process.stdout.readline().startswith("sweep: law pid, 20 points")
        deadline = time.monotonic() + 60
        workers = []
        while len(workers) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
            workers = _workers_of(process.pid)
        time.sleep(1.0)     # the workers are simulating
        if group:
            os.killpg(process.pid, signum)
        else:
            process.send_signal(signum)
        _, stderr = process.communicate(timeout=60)
    finally:
        process.kill()
    return process.returncode, stderr, workers


@pytest.mark.skipif(os.name != "posix", reason="sends signals")
@pytest.mark.parametrize("signum,group,status,words", [
    (signal.SIGINT, True, 130, "interrupted"),
    (signal.SIGTERM, False, 143, "terminated (SIGTERM)"),
])
def test_a_stopped_sweep_stops_its_workers_and_leaves_no_debris(tmp_path, signum, group,
                                                                 status, words):
    returncode, stderr, workers = _stop_under_way(tmp_path, signum, group)
    assert returncode == status, stderr
    assert stderr == f"{PROG}: {words}\n"
    assert len(workers) >= 2
    # Stopped and joined before the command exited.
    assert not [worker for worker in workers if alive(worker)]
    out = tmp_path / "res"
    assert sorted(p.name for p in out.iterdir()) == ["run.json"]   # no debris
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
