"""The scenario dataclass and its model files."""

import json
from pathlib import Path

import pytest

import twolink_ctl as tc

MODELS = Path(__file__).resolve().parents[1] / "models"
DEFAULT_FILE = MODELS / "lewis_3_4_1.toml"


def test_default_is_lewis_example_3_4_1():
    s = tc.Scenario()
    assert s.arm == tc.ArmParams(1.0, 1.0, 1.0, 1.0, 9.8)
    assert s.model is None and s.controller_model == s.arm
    assert s.trajectory == tc.Sinusoid((0.1, 0.1), 1.0)
    assert (s.kp, s.kv, s.ki) == (100.0, 20.0, 500.0)
    assert s.x0 == (0.1, 0.0, 0.0, 0.0)
    assert (s.tf, s.samples) == (10.0, 1000)


def test_shipped_model_file_equals_the_builtin_default():
    assert tc.Scenario.from_toml(DEFAULT_FILE) == tc.Scenario()


def test_toml_and_json_round_trip(tmp_path):
    s = tc.Scenario(model=tc.ArmParams(m2=1.3), kp=64.0, x0=(0.2, -0.1, 0.5, 0.0),
                    method="Radau", rtol=1e-7)
    path = tmp_path / "s.toml"
    path.write_text(s.to_toml())
    assert tc.Scenario.from_toml(path) == s
    jpath = tmp_path / "run.json"
    jpath.write_text(json.dumps({"scenario": s.to_dict(), "laws": ["ct"]}))
    assert tc.Scenario.from_file(jpath) == s


def _edit(tmp_path, old, new):
    text = DEFAULT_FILE.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old,new,pattern", [
    ("m1 = 1.0 ", "mass1 = 1.0 ", r"unknown key arm\.mass1"),
    ("kv = 20.0", "kvv = 20.0", r"unknown key gains\.kvv \(did you mean 'kv'\?\)"),
    ("m2 = 1.0 ", "m2 = -1.0 ", r"arm\.m2 must be positive"),
    ("kp = 100.0", 'kp = "fast"', r"gains\.kp must be a number, got 'fast'"),
    # A string with a newline is shown escaped: the message stays one line.
    ("kp = 100.0", 'kp = "\\n"', r"gains\.kp must be a number, got '\\n' \(allowed"),
    ("samples = 1000", "samples = 1", r"simulation\.samples must be at least 2"),
    ("period = 1.0", "period = 0.0", r"trajectory\.period must be positive"),
    ("q = [0.1, 0.0]", "q = [0.1]", r"initial_state\.q must have 2 entries"),
    ('method = "LSODA"', 'method = "DOP54"', r"unknown solver method 'DOP54'"),
    ("[gains]", "[gain]", r"unknown section \[gain\] \(did you mean 'gains'\?\)"),
    ("tf = 10.0", "", r"missing key simulation\.tf"),
    ("ki = 500.0", "ki = 500.0\nki = 1.0", r"line \d+: not valid TOML"),
])
def test_bad_model_files_name_the_key_and_the_file(tmp_path, old, new, pattern):
    path = _edit(tmp_path, old, new)
    with pytest.raises(tc.ParameterError, match=pattern) as info:
        tc.Scenario.from_toml(path)
    assert str(path) in str(info.value)
    if new and "section" not in pattern and "TOML" not in pattern:
        assert info.value.line is not None
        line = path.read_text().splitlines()[info.value.line - 1]
        assert new.split("=")[0].strip().strip("[]") in line


def test_missing_model_file(tmp_path):
    with pytest.raises(tc.ParameterError, match="model file not found"):
        tc.Scenario.from_toml(tmp_path / "nope.toml")


@pytest.mark.parametrize("field,value", [("kp", 0.0), ("kv", -1.0), ("ki", -0.5),
                                         ("tf", 0.0), ("tf", float("nan")),
                                         ("samples", 2.5), ("samples", 10**8),
                                         ("x0", (0, 0, 0)),
                                         ("rtol", 0.0), ("method", "euler")])
def test_scenario_rejects_bad_values(field, value):
    with pytest.raises(tc.ParameterError, match=field):
        tc.Scenario().replace(**{field: value})


def test_solver_method_near_miss_suggests_the_real_name():
    with pytest.raises(tc.ParameterError, match=r"'rk45' \(did you mean 'RK45'\?\)"):
        tc.Scenario(method="rk45")
    with pytest.raises(tc.ParameterError, match=r"did you mean 'DOP853'"):
        tc.Scenario(method="DOP835")


def test_error_type_is_a_value_error():
    assert issubclass(tc.ParameterError, ValueError)


@pytest.mark.parametrize("path", [None, 3, b"model.toml"])
def test_a_model_file_named_by_something_else_than_a_path_is_one_line(path):
    with pytest.raises(tc.ParameterError, match="a model file is named by a path"):
        tc.Scenario.from_toml(path)
