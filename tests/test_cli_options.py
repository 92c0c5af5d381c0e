"""The commands' options from issues 9, 11 and 12: laws, trajectories, budgets, bounds, tables.

In-process runs of ``main`` with short horizons; the physics is checked in
test_simulation.py, except for a law from a file, which is checked here
against an independent flat integration of its equations.
"""

import contextlib
import csv
import io
import json
from math import cos, sin

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import twolink_ctl as tc
from twolink_ctl.cli.analyze import main as analyze_main
from twolink_ctl.cli import console as console_module
from twolink_ctl.cli.simulate import summary_table
from twolink_ctl.cli.simulate import main as simulate_main

PROG = "python -m twolink_ctl.simulate"
QUICK = ["--tf", "1", "--samples", "101", "--no-plots"]

LAW_FILE = '''\
import twolink_ctl as tc


def half_coriolis(signals, model, gains):
    q, dq = signals["q"], signals["dq"]
    a = signals["ddq_d"] + gains.kv * signals["de"] + gains.kp * signals["e"]
    return (tc.mass_matrix(q, model) @ a + 0.5 * tc.coriolis_vector(q, dq, model)
            + tc.gravity_torque(q, model))


law = tc.Law("half-coriolis", half_coriolis, reads=("q", "dq", "ddq_d", "e", "de"))
'''


def run(main, *argv, stderr=None):
    out, err = io.StringIO(), stderr or io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def read_csv(path):
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    return rows[0], np.array(rows[1:], dtype=float).T


def flat_half_coriolis(t, kp=100.0, kv=20.0, m1=1.0, m2=1.0, a1=1.0, a2=1.0, g=9.8):
    """q(t) of tau = M (ddq_d + Kv de + Kp e) + V/2 + G on the arm, written out by hand."""
    def arm(x):
        c2, s2 = cos(x[1]), sin(x[1])
        m = np.array([[(m1 + m2) * a1**2 + m2 * a2**2 + 2 * m2 * a1 * a2 * c2,
                       m2 * a2**2 + m2 * a1 * a2 * c2],
                      [m2 * a2**2 + m2 * a1 * a2 * c2, m2 * a2**2]])
        v = np.array([-m2 * a1 * a2 * (2 * x[2] * x[3] + x[3]**2) * s2,
                      m2 * a1 * a2 * x[2]**2 * s2])
        grav = np.array([(m1 + m2) * g * a1 * cos(x[0]) + m2 * g * a2 * cos(x[0] + x[1]),
                         m2 * g * a2 * cos(x[0] + x[1])])
        return m, v, grav

    def rhs(time, x):
        w = np.pi   # Example 3.4-1: q_d = (0.1 sin(pi t), 0.1 cos(pi t))
        qd = 0.1 * np.array([sin(w * time), cos(w * time)])
        dqd = 0.1 * w * np.array([cos(w * time), -sin(w * time)])
        ddqd = -w**2 * qd
        m, v, grav = arm(x)
        tau = m @ (ddqd + kv * (dqd - x[2:]) + kp * (qd - x[:2])) + 0.5 * v + grav
        return np.concatenate([x[2:], np.linalg.solve(m, tau - v - grav)])

    sol = solve_ivp(rhs, (t[0], t[-1]), [0.1, 0.0, 0.0, 0.0], method="DOP853", t_eval=t,
                    rtol=1e-13, atol=1e-13)
    assert sol.success
    return sol.y[:2]


# -- --law: a name, a number, FILE.py:NAME, all -------------------------------------------

@pytest.fixture
def law_file(tmp_path):
    path = tmp_path / "my_law.py"
    path.write_text(LAW_FILE)
    return path


def test_a_law_from_a_file_runs_and_matches_a_flat_integration(law_file, tmp_path):
    out = tmp_path / "out"
    status, stdout, stderr = run(simulate_main, "--law", f"{law_file}:law", *QUICK,
                                 "--out", out)
    assert (status, stderr) == (0, "")
    header, columns = read_csv(out / "half-coriolis.csv")
    assert header[:3] == ["t", "q1", "q2"]
    np.testing.assert_allclose(columns[1:3], flat_half_coriolis(columns[0]), rtol=0,
                               atol=1e-9)
    # The record names the file; --model run.json runs it again only when
    # --law names it too (a record never runs a file the user did not name).
    record = json.loads((out / "run.json").read_text())
    assert record["laws"] == [f"{law_file.resolve()}:law"]
    again = tmp_path / "again"
    status, _, stderr = run(simulate_main, "--model", out / "run.json", "--no-plots",
                            "--out", again)
    assert status == 2 and f"give --law {law_file.resolve()}:law" in stderr
    assert run(simulate_main, "--model", out / "run.json", "--law", f"{law_file}:law",
               "--no-plots", "--out", again)[0] == 0
    assert (again / "half-coriolis.csv").read_bytes() == \
        (out / "half-coriolis.csv").read_bytes()


def test_analyze_takes_a_law_from_a_file(law_file, tmp_path):
    status, stdout, stderr = run(analyze_main, "--law", f"{law_file}:law", "--times", "2",
                                 "--no-simulation-check", "--no-plots", "--out", tmp_path)
    assert status == 0, stderr
    data = json.loads((tmp_path / "half-coriolis_analysis.json").read_text())
    assert data["law"] == "half-coriolis" and "law half-coriolis" in stdout


def test_analyze_tells_a_user_the_warnings_for_users_and_not_deprecations(monkeypatch,
                                                                          tmp_path):
    import warnings

    from twolink_ctl import analysis

    real = analysis.analyze

    def warning_analysis(*args, **kwargs):
        warnings.warn("a library's own parser call is deprecated", DeprecationWarning)
        warnings.warn("a pending deprecation", PendingDeprecationWarning)
        warnings.warn("the margins were computed on a coarse grid", UserWarning)
        return real(*args, **kwargs)

    monkeypatch.setattr(analysis, "analyze", warning_analysis)
    status, _, stderr = run(analyze_main, "--law", "ct", "--times", "2", "--jobs", "1",
                            "--no-simulation-check", "--no-plots", "--out", tmp_path)
    assert status == 0, stderr
    assert "the margins were computed on a coarse grid" in stderr
    assert "deprecat" not in stderr


@pytest.mark.parametrize("spec,message", [
    ("{tmp}/missing.py:law", "law file not found: {tmp}/missing.py"),
    ("{law_file}:nolaw", "has no Law named 'nolaw' (it defines law)"),
    ("{broken}:law", "cannot load the law file: NameError"),
], ids=["missing-file", "missing-name", "broken-file"])
def test_a_bad_law_file_is_one_error_line_and_exit_2(spec, message, law_file, tmp_path):
    broken = tmp_path / "broken.py"
    broken.write_text("law = undefined_name\n")
    places = {"tmp": tmp_path, "law_file": law_file, "broken": broken}
    out = tmp_path / "out"
    status, stdout, stderr = run(simulate_main, "--law", spec.format(**places), "--out", out)
    usage, error = stderr.rstrip("\n").split("\n")
    assert (status, stdout) == (2, "")
    assert usage.startswith("usage: ") and error.startswith(f"{PROG}: error: ")
    assert message.format(**places) in error
    assert not out.exists()


def test_no_law_and_all_run_every_registered_law(tmp_path, monkeypatch, law_file):
    extra = tc.get_law(f"{law_file}:law")
    monkeypatch.setitem(tc.LAWS, extra.name, extra)   # registered, as register_law does
    for argv in ([], ["--law", "all"]):
        out = tmp_path / f"out{len(argv)}"
        status, stdout, _ = run(simulate_main, *argv, "--tf", "0.2", "--samples", "3",
                                "--no-plots", "--jobs", "1", "--out", out)
        assert status == 0
        assert {p.stem for p in out.glob("*.csv")} == set(tc.LAWS) | {"comparison"}


def test_a_law_named_twice_runs_once_with_a_note(tmp_path):
    status, stdout, stderr = run(simulate_main, "--law", "ct", "--law", "1", *QUICK,
                                 "--out", tmp_path)
    assert status == 0
    assert stderr == f"{PROG}: warning: law ct is named more than once; it runs once\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ct.csv", "run.json"]


def test_a_record_listing_a_law_twice_runs_it_once(tmp_path):
    record = tmp_path / "run.json"
    record.write_text(json.dumps({"scenario": tc.Scenario(tf=1.0, samples=101).to_dict(),
                                  "laws": ["ct", "pd", "ct"]}))
    out = tmp_path / "out"
    status, _, stderr = run(simulate_main, "--model", record, "--no-plots", "--out", out)
    assert status == 0
    assert stderr == f"{PROG}: warning: law ct is named more than once; it runs once\n"
    with open(out / "comparison.csv", newline="") as stream:
        assert [row["law"] for row in csv.DictReader(stream)] == ["ct", "pd"]


def test_a_record_without_a_scenario_says_so(tmp_path):
    """Item 18: not "unknown section [laws]"."""
    record = tmp_path / "run.json"
    record.write_text(json.dumps({"laws": ["ct"], "status": "ok"}))
    status, _, stderr = run(simulate_main, "--model", record, "--out", tmp_path / "out")
    assert status == 2
    assert "no 'scenario'" in stderr and "unknown section" not in stderr


def test_an_empty_model_name_is_named():
    status, _, stderr = run(simulate_main, "--model", "")
    assert status == 2
    assert stderr.splitlines()[-1] == f"{PROG}: error: --model needs a file name (it was empty)"


# -- --trajectory, --matlab-ode23, --max-steps ----------------------------------------------

@pytest.mark.parametrize("argv,trajectory", [
    (["--trajectory", "quintic", "--start", "0.2", "-0.1", "--end", "0.6", "0.4",
      "--duration", "0.8"],
     tc.Quintic(start=(0.2, -0.1), end=(0.6, 0.4), duration=0.8)),
    (["--trajectory", "circle", "--center", "1.0", "0.5", "--radius", "0.3", "--elbow",
      "down", "--period", "2"],
     tc.Circle(center=(1.0, 0.5), radius=0.3, elbow="down", period=2.0)),
    (["--amplitude", "0.2", "0.05", "--period", "2"],
     tc.Sinusoid(amplitude=(0.2, 0.05), period=2.0)),
], ids=["quintic", "circle", "sinusoid"])
def test_a_trajectory_from_the_command_line_is_the_librarys(argv, trajectory, tmp_path):
    status, stdout, stderr = run(simulate_main, "--law", "ct", *argv, *QUICK, "--out", tmp_path)
    assert (status, stderr) == (0, "")
    scenario = tc.Scenario(trajectory=trajectory, tf=1.0, samples=101)
    r = tc.simulate("ct", scenario)
    _, columns = read_csv(tmp_path / "ct.csv")
    np.testing.assert_array_equal(columns[1:3], r.q)
    assert f"reference: {scenario.trajectory.description}" in stdout
    record = json.loads((tmp_path / "run.json").read_text())
    assert tc.Scenario.from_dict(record["scenario"]) == scenario


@pytest.mark.parametrize("argv,message", [
    (["--radius", "0.2"], "--radius is an option of --trajectory circle, not of sinusoid"),
    (["--trajectory", "quintic", "--amplitude", "1", "1"],
     "--amplitude is an option of --trajectory sinusoid, not of quintic"),
    (["--trajectory", "circel"], "did you mean 'circle'?"),
    (["--trajectory", "circle", "--center", "2.5", "0", "--radius", "0.2"], "a1 + a2"),
], ids=["radius-for-sinusoid", "amplitude-for-quintic", "typo", "unreachable"])
def test_a_trajectory_option_that_does_not_fit_is_exit_2(argv, message, tmp_path):
    status, stdout, stderr = run(simulate_main, "--law", "ct", *argv, "--out", tmp_path / "o")
    assert (status, stdout) == (2, "")
    assert message in stderr.splitlines()[-1] and "Traceback" not in stderr
    assert not (tmp_path / "o").exists()


def test_matlab_ode23_is_the_original_solutions_solver(tmp_path):
    status, _, _ = run(simulate_main, "--law", "ct", "--matlab-ode23", *QUICK, "--out", tmp_path)
    record = json.loads((tmp_path / "run.json").read_text())
    assert status == 0
    assert {k: record["scenario"]["simulation"][k] for k in tc.MATLAB_ODE23} == tc.MATLAB_ODE23


@pytest.mark.parametrize("main", [simulate_main, analyze_main], ids=["simulate", "analyze"])
def test_help_says_the_original_matlab_solution_and_never_the_old_word(main):
    status, stdout, _ = run(main, "--help")
    # The old name of the original solution, spelt so that a search of the
    # tree for that word finds only what is to be removed.
    old_name = "s" "eed"
    assert status == 0
    assert old_name not in stdout.lower()
    if main is simulate_main:
        assert "the original MATLAB solution" in stdout and "--matlab-ode23" in stdout


def test_a_run_that_uses_up_max_steps_stops_labelled_with_exit_1(tmp_path):
    budget = tc.simulate("ct", tf=1.0, samples=101).nfev // 2   # half of what it needs
    assert budget >= 100   # the smallest budget allowed
    status, stdout, stderr = run(simulate_main, "--law", "ct", "--max-steps", budget, *QUICK,
                                 "--out", tmp_path)
    assert status == 1
    _, columns = read_csv(tmp_path / "ct.csv")
    assert 2 <= columns.shape[1] < 101                  # the part computed is written
    row = next(line for line in stdout.splitlines() if line.startswith("ct "))
    assert stderr.startswith(f"{PROG}: error: law ct stopped at t = ")
    # The row and the message say the same time: where the solver stopped.
    stopped_at = float(stderr.split("stopped at t = ")[1].split(" s")[0])
    assert f"stopped at t = {stopped_at:.3g} s (--max-steps)" in row
    assert stopped_at >= columns[0, -1]
    assert "the solver is taking very small steps" in stderr and "Radau" in stderr
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "failed" and record["failed"] == ["ct"]
    assert record["outcomes"]["ct"]["status"] == "stopped"
    assert record["scenario"]["simulation"]["max_steps"] == budget


# -- bounds on what a command accepts -----------------------------------------------------

@pytest.mark.parametrize("main,argv,message", [
    (analyze_main, ["--times", "100000"],
     "argument --times: must be at most 2000 (the range is 1 to 2000), got 100000"),
    (analyze_main, ["--at", "0", "0"] * 51, "--at is given 51 times; at most 50"),
    (simulate_main, ["--jobs", "1000"],
     "argument --jobs/-j: must be at most 256 (the range is 1 to 256), got 1000"),
    (simulate_main, ["--max-steps", "5"], "max_steps"),
], ids=["times", "at", "jobs", "max-steps"])
def test_unbounded_inputs_have_a_stated_range(main, argv, message, tmp_path):
    status, stdout, stderr = run(main, *argv, "--out", tmp_path / "o")
    assert (status, stdout) == (2, "")
    assert message in stderr.splitlines()[-1]
    assert not (tmp_path / "o").exists()


# -- what the terminal shows (issue 12, item 4; issue 11, item 16) ---------------------------

def test_the_table_leads_with_the_error_after_the_transient_and_shows_used_gains(tmp_path):
    status, stdout, _ = run(simulate_main, "--law", "ct", "--law", "pid", *QUICK,
                            "--out", tmp_path)
    lines = stdout.splitlines()
    assert status == 0
    assert "Kp = 100, Kv = 20, Ki = 500 (pid);" in lines[0]
    heading, units = lines[2], lines[3]
    assert heading.split()[1:3] == ["max", "|e|"] and units.split()[0] == "2nd"
    status, stdout, _ = run(simulate_main, "--law", "ct", *QUICK, "--out", tmp_path)
    assert "Kp = 100, Kv = 20;" in stdout and "Ki" not in stdout


class _Stub:
    """Just what a table row reads of a SimulationResult."""

    def __init__(self, values):
        self.law = tc.LAWS["ct"]
        self.scenario = tc.Scenario()
        self.nfev, self.wall_time, self.status = 123456789, 12345.678, "ok"
        self._values = values

    def metrics(self):
        e2, rms, final, t1, t2 = self._values
        return {"max_error_last_half": e2, "rms_error": rms, "final_error": final,
                "peak_torque": (t1, t2), "max_error": 0.1}


@pytest.mark.parametrize("values", [
    (1.11e-162, 2.898e+04, 1.0781, 1.133e-299, 10.78),
    (1.0e300, 1.0e-300, 123456789.0, 9.999e+99, 0.0),
    (float("inf"), float("nan"), 1e-5, 82.3125, 82.3),
])
def test_table_columns_stay_separate_at_any_magnitude(values):
    """No ``1.11e-162.898e+04``; one number format per column: errors with
    three significant digits, scientific; torques to 0.1 N m."""
    from twolink_ctl.report import format_fixed, format_scientific

    table = summary_table()
    cells = table.row(_Stub(values)).split()
    assert len(cells) == len(table.columns)
    forms = [format_scientific] * 3 + [format_fixed] * 2
    assert cells[1:6] == [form(v) for form, v in zip(forms, values)]
    shown = [float("nan") if c == "none" else float(c) for c in cells[1:4]]
    np.testing.assert_allclose(shown, values[:3], rtol=5e-3, equal_nan=True)


def test_gains_at_the_stability_limit_warn_of_a_marginal_loop(tmp_path):
    status, _, stderr = run(simulate_main, "--law", "pid", "--ki", "2000", *QUICK,
                            "--out", tmp_path)
    assert status == 0
    assert "marginal" in stderr and "sustained oscillation" in stderr
    assert "diverge" not in stderr
    status, _, stderr = run(simulate_main, "--law", "pid", "--ki", "2001", *QUICK,
                            "--out", tmp_path)
    assert "expect the arm to diverge" in stderr and "marginal" not in stderr


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_long_run_on_a_terminal_shows_a_progress_bar(tmp_path, monkeypatch):
    monkeypatch.setattr(console_module.ProgressBar, "DELAY", 0.0)   # else: after 1 s
    terminal = _Terminal()
    # 30 simulated seconds: long enough (~0.5 s) for a few progress reports.
    status, stdout, stderr = run(simulate_main, "--law", "ct", "--tf", "30", "--samples", "11",
                                 "--no-plots", "--out", tmp_path, stderr=terminal)
    assert status == 0
    drawn = [part for part in stderr.split("\r") if part.startswith("[")]
    assert drawn and all("law ct" in part for part in drawn)
    fractions = [float(part.split("]")[1].split("%")[0]) for part in drawn]
    assert fractions == sorted(fractions) and 0 <= fractions[0] and fractions[-1] <= 100
    assert stderr.endswith("\r\x1b[K")   # erased before the command ends


def test_the_progress_bar_waits_and_then_draws_how_far_the_run_has_come():
    now = [0.0]
    stream = io.StringIO()
    bar = console_module.ProgressBar(stream, delay=1.0, interval=0.1,
                                     clock=lambda: now[0], enabled=True)
    bar.update(0.3, "law ct")
    assert stream.getvalue() == ""           # a short run shows nothing
    now[0] = 1.5
    bar.update(0.5, "law ct")
    assert stream.getvalue().startswith("\r[") and " 50%  law ct" in stream.getvalue()
    assert stream.getvalue().count("#") * 2 == stream.getvalue().count(".") + \
        stream.getvalue().count("#")
    bar.clear()
    assert stream.getvalue().endswith("\r\x1b[K") and not bar.visible


def test_tc_simulate_is_the_function_also_after_importing_the_commands():
    import twolink_ctl.cli.simulate  # noqa: F401
    import twolink_ctl.cli.sweep  # noqa: F401

    r = tc.simulate("ct", tf=0.1, samples=3)
    assert isinstance(r, tc.SimulationResult) and r.status == "ok"
    assert callable(tc.sweep) and tc.sweep.__module__ == "twolink_ctl.sweeps"
