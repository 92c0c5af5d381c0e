"""The commands' options of issue 13: payload, model error, torque limit, anti-windup."""

import contextlib
import csv
import io
import re

import numpy as np
import pytest

import twolink_ctl as tc
from twolink_ctl.cli.analyze import main as analyze_main
from twolink_ctl.cli.simulate import main as simulate_main
from twolink_ctl.cli.sweep import main as sweep_main

QUICK = ["--tf", "2", "--samples", "201", "--no-plots"]


def run(main, *argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def test_a_limited_run_writes_applied_and_commanded_torque(tmp_path):
    status, out, err = run(simulate_main, "--law", "pid", "--tau-max", "32,11",
                           "--anti-windup", "backcalc", *QUICK, "--out", tmp_path)
    assert status == 0, err
    with open(tmp_path / "pid.csv", newline="") as stream:
        rows = list(csv.reader(stream))
    assert rows[0][9:13] == ["tau1", "tau2", "tau1_cmd", "tau2_cmd"]
    data = np.array(rows[1:], dtype=float).T
    expected = tc.simulate("pid", tau_max=(32.0, 11.0), anti_windup="backcalc",
                           tf=2.0, samples=201)
    np.testing.assert_array_equal(data[9:11], expected.tau)
    np.testing.assert_array_equal(data[11:13], expected.tau_cmd)
    assert np.abs(data[9]).max() <= 32.0 and np.abs(data[10]).max() <= 11.0
    assert "pid torque limit (joint 1: limit 32 N m, commanded up to" in out
    record = (tmp_path / "run.json").read_text()
    assert '"tau_max": [\n' in record or '"tau_max": [32.0, 11.0]' in record


def test_one_limit_serves_both_joints_and_payload_and_model_error_apply(tmp_path):
    status, out, err = run(simulate_main, "--law", "ct", "--tau-max", "500", "--payload",
                           "0.5", "--model-error", "0.1", *QUICK, "--out", tmp_path)
    assert status == 0, err
    s = tc.Scenario.from_file(tmp_path / "run.json")
    assert s.tau_max == (500.0, 500.0) and s.arm.payload == 0.5
    assert s.controller_model.m2 == pytest.approx(1.1) and s.controller_model.payload == 0.0


def test_anti_windup_with_several_laws_applies_where_there_is_an_integral(tmp_path):
    status, out, err = run(simulate_main, "--law", "ct", "--law", "pid", "--tau-max", "40",
                           "--anti-windup", "clamp", *QUICK, "--out", tmp_path)
    assert status == 0, err
    assert {"ct.csv", "pid.csv"} <= {p.name for p in tmp_path.iterdir()}


@pytest.mark.parametrize("main,argv,message", [
    (simulate_main, ["--payload", "-1"], "payload = -1.0 is outside the range 0 to 1000"),
    (simulate_main, ["--tau-max", "0"], r"tau_max\[0\] must be positive"),
    (simulate_main, ["--tau-max=-5,3"], r"tau_max\[0\] must be positive"),
    (simulate_main, ["--tau-max", "1,2,3"], "one limit for both joints or two"),
    (simulate_main, ["--tau-max", "x"], "not a number: 'x'"),
    (simulate_main, ["--anti-windup", "clamp"], "needs a torque limit"),
    (simulate_main, ["--law", "ct", "--tau-max", "30", "--anti-windup", "clamp"],
     "needs a law with integral action .pid.; ct has none"),
    (simulate_main, ["--anti-windup", "clamb", "--tau-max", "30"], "invalid choice: 'clamb'"),
    (simulate_main, ["--model-error", "-1"], "model_error = -1.0 is outside the range"),
    (analyze_main, ["--law", "pd", "--tau-max", "30", "--anti-windup", "backcalc"],
     "needs a law with integral action"),
    (sweep_main, ["--law", "ct", "--ki", "100,200", "--tau-max", "30", "--anti-windup",
                  "clamp"], "needs a law with integral action"),
])
def test_bad_values_are_one_line_and_write_nothing(tmp_path, main, argv, message):
    out_dir = tmp_path / "out"
    status, out, err = run(main, *argv, "--out", out_dir)
    assert status == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) <= 2 and re.search(message, lines[-1]), err
    assert not out_dir.exists()


def test_unknown_model_file_keys_get_a_suggestion(tmp_path):
    text = tc.Scenario(tau_max=(30.0, 10.0)).to_toml().replace("tau_max", "tau_maks")
    path = tmp_path / "m.toml"
    path.write_text(text)
    status, out, err = run(simulate_main, "--model", path, *QUICK, "--out", tmp_path / "o")
    assert status == 2 and "did you mean 'tau_max'" in err
