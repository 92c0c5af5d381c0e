"""``python -m twolink_ctl.simulate``: files, numbers, messages and exit codes.

Most runs call ``main([...])`` in-process (fast); a few start the real
entry point with ``sys.executable`` from a foreign working directory.
Horizons are short (2 s, 101-201 samples): the CLI is under test here, the
physics in test_simulation.py.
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
from pathlib import Path

import numpy as np
import pytest

import twolink_ctl as tc
from twolink_ctl import simulation
from twolink_ctl.cli import output
from twolink_ctl.cli.simulate import COMPARISON_COLUMNS
from twolink_ctl.cli.simulate import main

LAW_NAMES = tuple(tc.LAWS)
SEVEN = ("angles", "velocities", "phase", "tool_desired", "tool_path", "torques", "errors")
SHORT = ["--tf", "2", "--samples", "201"]
PROG = "python -m twolink_ctl.simulate"
MODELS = Path(__file__).resolve().parents[1] / "models"


def run_main(*argv):
    """``main(argv)`` with its output captured: (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def law_files(law, fmt="png", animate=False):
    names = {f"{law}.csv", f"{law}_summary.{fmt}"} | {f"{law}_{f}.{fmt}" for f in SEVEN}
    if tc.get_law(law).states:   # the controller's own states
        names.add(f"{law}_states.{fmt}")
    return names | ({f"{law}_arm.gif"} if animate else set())


def read_csv(path):
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float).T


@pytest.fixture(scope="module")
def pid_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pid") / "results"
    status, stdout, stderr = run_main("--law", "pid", *SHORT, "--animate", "--out", out)
    return {"status": status, "stdout": stdout, "stderr": stderr, "out": out}


@pytest.fixture(scope="module")
def all_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("all") / "results"
    status, stdout, stderr = run_main("--tf", "2", "--samples", "101", "--out", out)
    return {"status": status, "stdout": stdout, "stderr": stderr, "out": out}


@pytest.fixture(scope="module")
def diverged_run(tmp_path_factory):
    # Ki = 1e6 is far above Kp*Kv = 2000: the arm spins up within 0.2 s.
    out = tmp_path_factory.mktemp("diverged") / "results"
    status, stdout, stderr = run_main("--law", "4", "--ki", "1e6", *SHORT, "--out", out)
    return {"status": status, "stdout": stdout, "stderr": stderr, "out": out}


# -- one law, end to end ------------------------------------------------------

def test_one_law_writes_every_file_and_nothing_else(pid_run):
    assert pid_run["status"] == 0, pid_run["stderr"]
    assert pid_run["stderr"] == ""
    written = {p.name for p in pid_run["out"].iterdir()}
    assert written == law_files("pid", animate=True) | {"run.json"}
    for name in written:
        assert (pid_run["out"] / name).stat().st_size > 0, name
    with open(pid_run["out"] / "pid_summary.png", "rb") as stream:
        assert stream.read(4) == b"\x89PNG"


def test_csv_is_exactly_the_library_run(pid_run):
    header, columns = read_csv(pid_run["out"] / "pid.csv")
    assert header == ["t", "q1", "q2", "dq1", "dq2", "q1d", "q2d", "e1", "e2",
                      "tau1", "tau2", "eps1", "eps2"]
    r = tc.simulate("pid", tf=2.0, samples=201)
    expected = np.vstack([r.t, r.q, r.dq, r.q_desired, r.e, r.tau, r.eps])
    np.testing.assert_array_equal(columns, expected)   # bit for bit


def test_summary_row_shows_the_runs_own_numbers(pid_run):
    lines = pid_run["stdout"].splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("law "))
    assert "max |e|" in lines[header] and "RHS" in lines[header]
    assert "[rad]" in lines[header + 1] and "[N m]" in lines[header + 1]
    assert "2nd half" in lines[header + 1]
    row = lines[header + 2].split()
    m = tc.simulate("pid", tf=2.0, samples=201).metrics()
    assert row[0] == "pid"
    # It leads with the error after the transient; the whole run's max |e|
    # (the initial error, 0.1 for every law) is not shown.  Errors have three
    # significant digits, torques one decimal.
    assert row[1:4] == [f"{m[k]:.2e}" for k in ("max_error_last_half", "rms_error",
                                                 "final_error")]
    assert f"{m['max_error']:.2e}" not in row
    assert row[4:6] == [f"{v:.1f}" for v in m["peak_torque"]]
    assert row[6] == tc.Scenario().method and int(row[7]) > 100
    assert lines[-1].startswith("wrote 11 files to ")
    assert all(len(line) <= 90 for line in lines[header:header + 3])


def test_run_json_records_scenario_laws_versions_and_command(pid_run):
    record = json.loads((pid_run["out"] / "run.json").read_text())
    assert tc.Scenario.from_dict(record["scenario"]) == tc.Scenario(tf=2.0, samples=201)
    assert record["laws"] == ["pid"]
    assert set(record["versions"]) == {"twolink_ctl", "control", "numpy", "scipy",
                                       "matplotlib", "python"}
    assert record["command"][:3] == ["python", "-m", "twolink_ctl.simulate"]
    assert record["command"][3:6] == ["--law", "pid", "--tf"]
    assert record["status"] == "ok"
    assert record["results"][0]["law"] == "pid"


def test_run_json_reruns_the_same_run(pid_run, tmp_path):
    again = tmp_path / "again"
    status, _, stderr = run_main("--model", pid_run["out"] / "run.json", "--no-plots",
                                 "--out", again)
    assert status == 0, stderr
    # The same law (taken from the record) and the same numbers, bit for bit.
    assert {p.name for p in again.iterdir()} == {"pid.csv", "run.json"}
    assert (again / "pid.csv").read_bytes() == (pid_run["out"] / "pid.csv").read_bytes()
    first = json.loads((pid_run["out"] / "run.json").read_text())
    second = json.loads((again / "run.json").read_text())
    assert second["scenario"] == first["scenario"] and second["laws"] == first["laws"]


def test_a_model_file_and_an_override(tmp_path):
    status, stdout, stderr = run_main("--model", MODELS / "lewis_3_4_1.toml", "--law", "ct",
                                      "--kp", "64", "--kv", "16", "--tf", "1", "--samples",
                                      "11", "--no-plots", "--out", tmp_path)
    assert status == 0, stderr
    assert "Kp = 64, Kv = 16" in stdout
    _, columns = read_csv(tmp_path / "ct.csv")
    model = tc.Scenario.from_file(MODELS / "lewis_3_4_1.toml")
    r = tc.simulate("ct", model, kp=64.0, kv=16.0, tf=1.0, samples=11)
    np.testing.assert_array_equal(columns[1:3], r.q)


# -- all four laws ------------------------------------------------------------

def test_all_writes_every_law_and_the_comparison(all_run):
    assert all_run["status"] == 0, all_run["stderr"]
    written = {p.name for p in all_run["out"].iterdir()}
    expected = set().union(*(law_files(law) for law in LAW_NAMES))
    expected |= {"comparison.csv", "comparison_errors.png", "run.json"}
    assert written == expected
    assert all((all_run["out"] / name).stat().st_size > 0 for name in written)
    rows = [line.split()[0] for line in all_run["stdout"].splitlines()
            if line.split() and line.split()[0] in LAW_NAMES]
    assert rows == list(LAW_NAMES)


def test_comparison_csv_is_the_summary_table(all_run):
    with open(all_run["out"] / "comparison.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert tuple(rows[0]) == COMPARISON_COLUMNS
    assert [row["law"] for row in rows] == list(LAW_NAMES)
    for row in rows:
        m = tc.simulate(row["law"], tf=2.0, samples=101).metrics()
        assert float(row["max_error_last_half"]) == m["max_error_last_half"]
        assert float(row["peak_torque2"]) == m["peak_torque"][1]
        assert row["diverged_at"] == "" and row["method"] == tc.Scenario().method
    # The lesson in one column: exact computed torque tracks best.
    late = {row["law"]: float(row["max_error_last_half"]) for row in rows}
    assert late["ct"] < late["ct-gravity"] < late["pd-gravity"]


def test_existing_results_folder_is_not_wiped(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "ct.csv").write_text("an older run")
    status, _, _ = run_main("--law", "ct", "--tf", "0.5", "--samples", "6", "--no-plots",
                            "--out", tmp_path)
    assert status == 0
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert (tmp_path / "ct.csv").read_text().startswith("t,q1,q2")
    assert not list(tmp_path.glob("*.part")) and not list(tmp_path.glob(".*"))


def test_quiet_prints_nothing(tmp_path):
    status, stdout, stderr = run_main("--law", "ct", "--tf", "0.5", "--samples", "6",
                                      "--no-plots", "--quiet", "--out", tmp_path)
    assert (status, stdout, stderr) == (0, "", "")
    assert (tmp_path / "ct.csv").exists()


def test_a_file_that_cannot_be_written_is_named_and_the_rest_is_written(tmp_path):
    (tmp_path / "ct_phase.png").mkdir()   # a folder where a figure should go
    status, _, stderr = run_main("--law", "ct", "--tf", "0.5", "--samples", "26",
                                 "--out", tmp_path)
    assert status == 1
    assert "Traceback" not in stderr
    assert stderr.strip() == (f"{PROG}: error: law ct: cannot write "
                              f"{tmp_path / 'ct_phase.png'}: Is a directory")
    written = {p.name for p in tmp_path.iterdir()}
    assert written == law_files("ct") | {"run.json"}
    assert (tmp_path / "ct_phase.png").is_dir() and (tmp_path / "ct_errors.png").is_file()
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["failed"] == ["ct"] and "ct_phase.png" not in record["files"]


def test_show_without_a_display_says_so_and_still_writes(tmp_path):
    status, _, stderr = run_main("--law", "ct", "--tf", "0.5", "--samples", "26",
                                 "--show", "--out", tmp_path)
    assert status == 0
    assert stderr == (f"{PROG}: warning: --show: no interactive display here; "
                      "the figures are only written\n")
    assert {p.name for p in tmp_path.iterdir()} == law_files("ct") | {"run.json"}
    import matplotlib.pyplot as plt
    plt.close("all")


def test_help_explains_units_and_shows_examples():
    status, stdout, _ = run_main("--help")
    assert status == 0
    for text in ("[1/s^2]", "[1/s]", "[1/s^3]", "[s]", "[rad, rad, rad/s, rad/s]",
                 "--matlab-ode23", "--animate", "--log-errors", "run.json", "exit status"):
        assert text in stdout, text
    examples = stdout.split("examples:")[1].split("files written")[0]
    assert examples.count(f"{PROG}") >= 3


# -- divergence and failures ----------------------------------------------------

def test_unstable_gains_warn_then_run_and_divergence_exits_1(diverged_run):
    assert diverged_run["status"] == 1
    stderr = diverged_run["stderr"]
    assert "Traceback" not in stderr
    warning, error = stderr.strip().splitlines()
    assert warning.startswith(f"{PROG}: warning: law pid: Ki = 1e+06 >= Kp*Kv = 2000")
    assert "Ki < Kp*Kv" in warning
    r = tc.simulate("pid", ki=1e6, tf=2.0, samples=201)
    assert error.startswith(f"{PROG}: error: law pid diverged at t = {r.diverged_at:.4g} s")
    assert f"diverged at t = {r.diverged_at:.3g} s" in diverged_run["stdout"]


def test_a_diverged_run_still_writes_its_partial_files(diverged_run):
    out = diverged_run["out"]
    assert {p.name for p in out.iterdir()} == law_files("pid") | {"run.json"}
    _, columns = read_csv(out / "pid.csv")
    r = tc.simulate("pid", ki=1e6, tf=2.0, samples=201)
    assert columns.shape[1] == len(r.t) < 201
    # The CSV ends at the last sample before the bound was crossed.
    assert columns[0, -1] <= r.diverged_at < columns[0, -1] + (r.t[1] - r.t[0])
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "diverged"
    assert record["results"][0]["diverged_at"] == r.diverged_at


def test_gains_just_inside_the_stability_limit_give_no_warning(tmp_path):
    status, _, stderr = run_main("--law", "pid", "--ki", "1900", *SHORT, "--no-plots",
                                 "--out", tmp_path)
    assert (status, stderr) == (0, "")


def test_a_solver_failure_is_a_message_and_exit_1(tmp_path, monkeypatch):
    def failing(law, scenario=None, **overrides):
        raise tc.SimulationError("law ct: the solver (RK23) failed at t = 0.5 s: "
                                 "Required step size is less than spacing between numbers.")

    monkeypatch.setattr(simulation, "simulate", failing)
    status, _, stderr = run_main("--law", "ct", "--no-plots", "--out", tmp_path)
    assert status == 1
    assert stderr.strip() == (f"{PROG}: error: law ct: the solver (RK23) failed at t = 0.5 s: "
                              "Required step size is less than spacing between numbers.")
    assert json.loads((tmp_path / "run.json").read_text())["failed"] == ["ct"]


def test_ctrl_c_stops_with_one_line_and_130_keeping_finished_files(tmp_path, monkeypatch):
    real = simulation.simulate

    def interrupted_at_the_second_law(law, scenario=None, **overrides):
        if tc.get_law(law).name == "ct-gravity":
            raise KeyboardInterrupt
        return real(law, scenario, **overrides)

    monkeypatch.setattr(simulation, "simulate", interrupted_at_the_second_law)
    # One law after another, so that what is finished before the stop is
    # fixed (in parallel, later laws may finish first; the Ctrl-C of a whole
    # parallel run is test_entry_point_ctrl_c_prints_one_line_and_exits_130).
    status, _, stderr = run_main("--tf", "0.5", "--samples", "26", "--no-plots",
                                 "--jobs", "1", "--out", tmp_path)
    assert status == 130
    assert stderr == f"{PROG}: interrupted\n"
    assert {p.name for p in tmp_path.iterdir()} == {"ct.csv", "run.json"}


def test_solver_advice_is_one_line_not_a_python_warning(tmp_path):
    # rtol = 1e-14 is accepted, and below what scipy can meet: it says so.
    status, _, stderr = run_main("--law", "ct", "--rtol", "1e-14", "--tf", "0.2",
                                 "--samples", "3", "--no-plots", "--out", tmp_path)
    assert status == 0
    assert stderr.startswith(f"{PROG}: warning: law ct: solver: ")
    assert "rtol" in stderr and len(stderr.splitlines()) == 1
    assert "Warning" not in stderr


# -- bad input: exit 2, one message, nothing written ------------------------------

def _write(path, text):
    path.write_text(text)
    return path


BAD_INPUT = [
    # (arguments, pattern the error message must contain)
    (["--law", "foo"], "unknown control law 'foo' (allowed: ct (1), ct-gravity (2)"),
    (["--law", "5"], "unknown control law '5'"),
    (["--law", "pdi"], "did you mean 'pd' or 'pid'?"),
    (["--kp", "abc"], "argument --kp: not a number: 'abc'"),
    (["--kv", "nan"], "argument --kv: not a finite number: 'nan'"),
    (["--kp", "0"], "kp must be positive, got 0.0"),
    (["--kv", "-20"], "kv must be positive, got -20.0"),
    (["--ki", "-1"], "ki = -1.0 is outside the range 0 to 1e+10"),
    (["--samples", "1"], "samples must be at least 2, got 1"),
    (["--samples", "10.5"], "argument --samples: not a whole number: '10.5'"),
    (["--tf", "-1"], "tf must be positive, got -1.0"),
    (["--tf", "0"], "tf must be positive, got 0.0"),
    (["--x0", "0.1", "0", "0"], "argument --x0: expected 4 arguments"),
    (["--x0", "0.1", "0", "0", "inf"], "argument --x0: not a finite number: 'inf'"),
    (["--method", "ode23"], "unknown solver method 'ode23' (allowed: RK45, RK23"),
    (["--rtol=-1e-6"], "rtol must be positive, got -1e-06"),
    (["--matlab-ode23", "--method", "RK45"], "--matlab-ode23 sets method, rtol and atol; "
                                             "do not also give --method"),
    (["--matlab-ode23", "--rtol", "1e-3", "--atol", "1e-6"], "do not also give --atol, --rtol"),
    (["--format", "jpg"], "argument --format: invalid choice: 'jpg'"),
    (["--show", "--no-plots"], "--show needs the figures"),
    (["--speed", "2"], "unrecognized arguments: --speed 2"),
    (["--law"], "argument --law: expected one argument"),
    (["--model", "{tmp}/missing.toml"], "missing.toml: model file not found"),
    (["--model", "{tmp}"], "model file is a directory"),
    (["--model", "{typo}"], "typo.toml, line 26: unknown key gains.kvv (did you mean 'kv'?)"),
    (["--model", "{negative_mass}"],
     "mass.toml, line {m1_line}: arm.m1 must be positive, got -1.0"),
    (["--model", "{not_toml}"], "not_toml.toml, line 1: not valid TOML"),
    (["--model", "{bad_record}"], "run.json: unknown control law 'computed'"),
    (["--out", "{a_file}"], "output folder '{a_file}' is a file, not a folder"),
    (["--out", "{a_file}/results"], "cannot write to output folder"),
    (["--out", ""], "--out needs a folder name"),
    (["--jobs", "0"], "argument --jobs/-j: must be at least 1, got 0"),
    (["--law", ""], "unknown control law ''"),
]


@pytest.fixture
def bad_inputs(tmp_path):
    lewis = (MODELS / "lewis_3_4_1.toml").read_text()
    record = {"scenario": tc.Scenario().to_dict(), "laws": ["computed"]}
    return {
        "tmp": str(tmp_path),
        "m1_line": 1 + next(i for i, line in enumerate(lewis.splitlines())
                            if line.startswith("m1 = 1.0")),
        "typo": str(_write(tmp_path / "typo.toml", lewis.replace("kv = 20.0", "kvv = 20.0"))),
        "negative_mass": str(_write(tmp_path / "mass.toml",
                                    lewis.replace("m1 = 1.0", "m1 = -1.0", 1))),
        "not_toml": str(_write(tmp_path / "not_toml.toml", "[arm\nm1 = 1")),
        "bad_record": str(_write(tmp_path / "run.json", json.dumps(record))),
        "a_file": str(_write(tmp_path / "a_file", "not a folder")),
    }


@pytest.mark.parametrize("argv,message", BAD_INPUT, ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_bad_input_exits_2_with_one_message_and_writes_nothing(argv, message, bad_inputs,
                                                               tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [a.format(**bad_inputs) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "results")]
    before = sorted(p.name for p in tmp_path.iterdir())
    status, stdout, stderr = run_main(*argv)
    assert status == 2
    assert stdout == ""
    assert "Traceback" not in stderr
    usage, error = stderr.rstrip("\n").split("\n")   # argparse style: two lines
    assert usage == f"usage: {PROG} [--law LAW] [options]"
    assert error.startswith(f"{PROG}: error: ")
    assert message.format(**bad_inputs) in error
    assert sorted(p.name for p in tmp_path.iterdir()) == before   # nothing written


def test_an_unwritable_output_folder_exits_2(tmp_path, monkeypatch):
    out = tmp_path / "locked"
    out.mkdir()

    def refused(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    # Root may write anywhere, so the refusal is simulated where the folder
    # is probed.
    monkeypatch.setattr(output.tempfile, "TemporaryFile", refused)
    status, _, stderr = run_main("--law", "ct", "--out", out)
    assert status == 2
    assert f"cannot write to output folder '{out}': Permission denied" in stderr
    assert list(out.iterdir()) == []


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="needs POSIX permissions and a non-root user")
def test_a_read_only_output_folder_exits_2(tmp_path):
    out = tmp_path / "locked"
    out.mkdir()
    out.chmod(0o555)
    try:
        status, _, stderr = run_main("--law", "ct", "--out", out)
    finally:
        out.chmod(0o755)
    assert status == 2 and "cannot write to output folder" in stderr
    assert list(out.iterdir()) == []


# -- the real entry point ----------------------------------------------------------

def _command(*argv):
    return [sys.executable, "-m", "twolink_ctl.simulate", *map(str, argv)]


def _environment():
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)   # the command must choose a headless backend itself
    return env


def test_entry_point_runs_from_any_folder_without_a_traceback(tmp_path):
    """The installed command, headless without MPLBACKEND, figures as PDF."""
    done = subprocess.run(_command("--law", "ct", "--tf", "1", "--samples", "51",
                                   "--format", "pdf"),
                          cwd=tmp_path, env=_environment(), capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    out = tmp_path / "results"   # the default folder, in the working directory
    assert {p.name for p in out.iterdir()} == law_files("ct", "pdf") | {"run.json"}
    for name in SEVEN + ("summary",):
        assert (out / f"ct_{name}.pdf").read_bytes().startswith(b"%PDF")


def _interrupt(tmp_path, wait):
    """Start the command in `tmp_path`, call ``wait(process)``, send Ctrl-C.

    Returns ``(returncode, stdout, stderr)``.
    """
    process = subprocess.Popen(_command("--no-plots", "--out", "res"), cwd=tmp_path,
                               env=_environment(), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        wait(process)
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        process.kill()
    return process.returncode, stdout, stderr


def _leftover_temporaries(folder):
    return [p for p in folder.iterdir() if p.suffix == ".part" or p.name.startswith(".")] \
        if folder.exists() else []


@pytest.mark.skipif(os.name != "posix", reason="sends SIGINT")
def test_ctrl_c_while_the_command_is_still_importing(tmp_path):
    """A Ctrl-C in the first second (python-control still importing) is one line too."""
    # The interpreter is up after 0.3 s; the package takes ~1 s to import.
    status, stdout, stderr = _interrupt(tmp_path, lambda process: time.sleep(0.3))
    assert status == 130, (stdout, stderr)
    assert stderr == f"{PROG}: interrupted\n"
    assert not _leftover_temporaries(tmp_path / "res")


def test_importing_the_package_leaves_ctrl_c_alone():
    code = ("import signal, twolink_ctl; "
            "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=_environment(), check=True).stdout
    assert out.strip() == "True"


def _run_under_way(process):
    # Wait for the table's first heading: the run is under way.
    deadline = time.monotonic() + 60
    while not process.stdout.readline().startswith("law ") and \
            time.monotonic() < deadline:
        pass


@pytest.mark.skipif(os.name != "posix", reason="sends SIGINT")
def test_entry_point_ctrl_c_prints_one_line_and_exits_130(tmp_path):
    status, stdout, stderr = _interrupt(tmp_path, _run_under_way)
    assert status == 130, (stdout, stderr)
    assert stderr == f"{PROG}: interrupted\n"
    assert (tmp_path / "res").is_dir()
    assert not _leftover_temporaries(tmp_path / "res")
