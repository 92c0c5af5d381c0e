"""``python -m twolink_ctl.analyze`` end to end, and every bad input it refuses."""

import json
import subprocess
import sys

import pytest

from twolink_ctl import analysis
from twolink_ctl.cli import analyze

FAST = ["--times", "3", "--no-simulation-check"]


def run_cli(argv, capsys):
    status = analyze.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def strict_json(path):
    def refuse(name):
        raise AssertionError(f"bare {name} in {path}")
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def test_one_law_writes_reports_figures_and_run_record(tmp_path, capsys):
    out = tmp_path / "out"
    status, text, err = run_cli(["--law", "pid", "--out", out] + FAST, capsys)
    assert status == 0, err
    names = {p.name for p in out.iterdir()}
    assert names == {"pid_analysis.json", "pid_analysis.md", "pid_poles.png", "pid_bode.png",
                     "pid_nyquist.png", "pid_margins.png", "pid_ki_sweep.png", "run.json"}
    assert all((out / name).stat().st_size > 0 for name in names)
    data = strict_json(out / "pid_analysis.json")
    assert data["ki_limit_linearized"] == pytest.approx(2000.0, rel=1e-7)
    assert data["margins"]["joint1"]["gain_margin"] == pytest.approx(0.25, rel=1e-8)
    assert (out / "pid_analysis.md").read_text(encoding="utf-8").startswith(
        "# Linearised analysis of law `pid`")
    record = strict_json(out / "run.json")
    assert record["laws"] == ["pid"]
    assert record["command"][-len(FAST):] == FAST
    assert record["analysis"]["verdicts"]["pid"]["stable"] is True
    # The printed report: tables, the three Ki limits, a verdict line.
    assert "joint 1    0.25 (lower)" in text
    assert "Routh-Hurwitz Kp Kv = 2000" in text
    assert "verdict: law pid: stable" in text


def test_all_laws_without_figures_match_the_library(tmp_path, capsys):
    out = tmp_path / "all"
    status, text, err = run_cli(["--out", out, "--no-plots", "--times", "2", "--at", "0.5", "1"]
                                + FAST[2:], capsys)
    assert status == 0, err
    for law in ("ct", "ct-gravity", "pd-gravity", "pid"):
        data = strict_json(out / f"{law}_analysis.json")
        assert data["law"] == law and data["times"] == [0.0, 1.0]
        assert data["margins_at"][0]["q"] == [0.5, 1.0]
        assert f"verdict: law {law}: stable" in text
    expected = analysis.analyze("ct", times=2, at=[(0.5, 1.0)]).to_json_dict()
    assert strict_json(out / "ct_analysis.json") == json.loads(json.dumps(expected))


def test_rerun_from_run_record(tmp_path, capsys):
    first, second = tmp_path / "first", tmp_path / "second"
    assert run_cli(["--law", "ct", "--kp", "25", "--kv", "6", "--no-plots", "--out", first]
                   + FAST, capsys)[0] == 0
    assert run_cli(["--law", "ct", "--model", first / "run.json", "--no-plots",
                    "--out", second] + FAST, capsys)[0] == 0
    assert strict_json(first / "ct_analysis.json") == strict_json(second / "ct_analysis.json")
    assert strict_json(second / "ct_analysis.json")["gains"]["kp"] == 25.0


def test_unstable_gains_are_a_result_not_an_error(tmp_path, capsys):
    out = tmp_path / "unstable"
    status, text, err = run_cli(["--law", "pid", "--ki", "2500", "--no-plots", "--out", out]
                                + FAST, capsys)
    assert status == 0
    assert "law pid: UNSTABLE" in text and "0.4647 ± 10.92j" in text
    data = strict_json(out / "pid_analysis.json")
    assert data["stable"] is False and data["max_real_part"] > 0
    assert "Traceback" not in err


def test_ctrl_c_stops_with_exit_130_and_no_partial_files(tmp_path, capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(analysis, "analyze", interrupted)
    out = tmp_path / "out"
    status, text, err = run_cli(["--law", "ct", "--out", out] + FAST, capsys)
    assert status == 130
    assert err.strip().endswith("interrupted") and "Traceback" not in err
    # Only the record is left, and it says how the run ended.
    assert sorted(p.name for p in out.iterdir()) == ["run.json"]
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"


BAD_INPUT = [
    (["--law", "lqr"], "unknown control law 'lqr'"),
    (["--law", "ctt"], "did you mean 'ct'"),
    (["--kp", "-1"], "kp must be positive"),
    (["--kv", "0"], "kv must be positive"),
    (["--ki", "-5"], "ki = -5.0 is outside the range 0 to 1e+10"),
    (["--kp", "abc"], "not a number: 'abc'"),
    (["--kv", "inf"], "not a finite number"),
    (["--times", "0"], "must be at least 1"),
    (["--times", "2.5"], "not a whole number"),
    (["--at", "0.1"], "expected 2 arguments"),
    (["--at", "nan", "0"], "not a finite number"),
    (["--tf", "-1"], "tf must be positive"),
    (["--format", "jpg"], "invalid choice: 'jpg'"),
    (["--model", "no/such/file.toml"], "model file not found"),
    (["--bogus"], "unrecognized arguments: --bogus"),
]


@pytest.mark.parametrize("argv,message", BAD_INPUT, ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_bad_input_exits_2_with_a_message_and_writes_nothing(argv, message, tmp_path, capsys):
    out = tmp_path / "out"
    status, text, err = run_cli(argv + ["--out", out], capsys)
    assert status == 2
    assert message in err
    assert "Traceback" not in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_bad_model_file_names_the_file_and_line(tmp_path, capsys):
    model = tmp_path / "arm.toml"
    model.write_text("[arm]\nm1 = 1.0\nm2 = -1.0\n", encoding="utf-8")
    status, text, err = run_cli(["--model", model, "--out", tmp_path / "out"], capsys)
    assert status == 2 and str(model) in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_output_folder_that_is_a_file(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("keep me", encoding="utf-8")
    status, text, err = run_cli(["--out", target] + FAST, capsys)
    assert status == 2 and "is a file" in err
    assert target.read_text(encoding="utf-8") == "keep me"
    assert [p.name for p in tmp_path.iterdir()] == ["taken"]


def test_module_runs_as_a_command_with_help():
    done = subprocess.run([sys.executable, "-m", "twolink_ctl.analyze", "--help"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0
    assert "--at Q1 Q2" in done.stdout and "LAW_analysis.json" in done.stdout
