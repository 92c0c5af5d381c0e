"""Hostile inputs to the Python API and model files: a clear error or a run that ends."""

import json

import numpy as np
import pytest

import twolink_ctl as tc
from twolink_ctl import modelfile
from twolink_ctl.simulation import divergence_bounds

MODEL = tc.Scenario().to_toml()


def write(tmp_path, text, name="m.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# -- values the checks used to accept and NumPy could not compute ----------------

@pytest.mark.parametrize("field,value", [
    ("m1", 1e155), ("m2", 1e200), ("a1", 1e-170), ("a2", 1e-9), ("g", 1e300),
    ("m1", 1e-6),
])
def test_arm_parameters_have_plausible_ranges(field, value):
    with pytest.raises(tc.ParameterError, match=f"{field} = .* is outside the range"):
        tc.ArmParams(**{field: value})


@pytest.mark.parametrize("overrides,message", [
    ({"kp": 1e300}, "kp = 1e.300 is outside the range"),
    ({"rtol": 1e-300, "atol": 1e-300}, "rtol = 1e-300 is outside the range 1e-14"),
    ({"tf": 5e-324}, "tf = 5e-324 is outside the range 1e-06"),
    ({"tf": 1e6}, "tf = 1000000.0 is outside the range"),
    ({"samples": 10_000_000}, "samples must be at most 1,000,000"),
])
def test_gains_tolerances_and_horizons_have_ranges(overrides, message):
    with pytest.raises(tc.ParameterError, match=message):
        tc.Scenario(**overrides)


def test_a_huge_amplitude_is_a_clear_error_or_a_run():
    with pytest.raises(tc.ParameterError, match="amplitude"):
        tc.Sinusoid(amplitude=(1e300, 0.1))


# -- runs that must complete: stable loops are not "diverged" -----------------------

@pytest.mark.parametrize("overrides", [
    {"kp": 1e6, "kv": 2000.0, "x0": (3.0, 0.0, 0.0, 0.0)},   # critically damped, fast
    {"x0": (300.0, 0.0, 0.0, 0.0)},
    {"trajectory": tc.Sinusoid(amplitude=(2000.0, 0.1))},
])
def test_stable_computed_torque_runs_are_not_declared_diverged(overrides):
    r = tc.simulate("ct", tf=0.5, samples=51, **overrides)
    assert r.status == "ok", r.stop_reason


def test_the_unstable_integral_gain_still_diverges_when_it_did():
    """Ki = 2500 > Kp Kv crossed at t = 9.17 s before the bounds scaled with the run."""
    r = tc.simulate("pid", ki=2500.0)
    assert r.status == "diverged"
    assert r.diverged_at == pytest.approx(9.17, rel=0.01)


def test_divergence_bounds_scale_with_the_run():
    default = divergence_bounds(tc.Scenario())
    fast = divergence_bounds(tc.Scenario(kp=1e6, kv=2000.0, x0=(3.0, 0.0, 0.0, 0.0)))
    assert 1000 < default[0] < 1100 and fast[0] > 10 * 1000 * 3.0
    assert default[1] == pytest.approx(np.pi + 0.1 + 0.1 * np.pi / 10 + 10 * 0.1 * np.pi**2 / 100)


# -- runs that would never end: the budget --------------------------------------------

def test_a_run_that_uses_up_its_budget_stops_and_says_why():
    r = tc.simulate("pid", tf=10.0, max_steps=500)
    assert r.status == "stopped" and not r.diverged
    assert "taking very small steps" in r.stop_reason and "Radau" in r.stop_reason
    assert 0 < r.t[-1] < 10.0 and r.nfev <= 500 + 20
    assert r.metrics()["max_error"] >= 0  # the partial result is usable


def test_progress_is_reported_with_simulated_time():
    seen = []
    tc.simulation.PROGRESS_INTERVAL, saved = 0.0, tc.simulation.PROGRESS_INTERVAL
    try:
        tc.simulate("ct", tf=1.0, samples=11, progress=lambda t, tf: seen.append((t, tf)))
    finally:
        tc.simulation.PROGRESS_INTERVAL = saved
    assert seen and all(tf == 1.0 for _, tf in seen)
    times = [t for t, _ in seen]
    assert times == sorted(times) and 0 <= times[0] and times[-1] <= 1.0


# -- solver failures with their real reason ---------------------------------------------

def test_a_solver_failing_at_its_first_step_says_why(monkeypatch):
    """python-control cannot wrap up a run with no step; the solver's reason survives."""
    def exploding(signals, model, gains):
        return np.array([np.inf if signals["q"][0] > -10 else 0.0, 0.0])

    law = tc.Law("explodes", exploding, ("q",))
    with pytest.raises(tc.SimulationError, match="law explodes: ") as err:
        tc.simulate(law, tf=1.0, samples=11)
    assert "State vector is the wrong shape" not in str(err.value)
    # Where LSODA runs take turns (SciPy before 1.17), asking it again for
    # the reason happens in the failed run's turn.
    import threading

    monkeypatch.setattr(tc.simulation, "_LSODA_TURNS", threading.RLock())
    with pytest.raises(tc.SimulationError, match="law explodes: "):
        tc.simulate(law, tf=1.0, samples=11)


# -- API calls with the wrong types --------------------------------------------------

@pytest.mark.parametrize("call,message", [
    (lambda: tc.simulate("ct", {"kp": 1}), "scenario must be a Scenario, got dict"),
    (lambda: tc.simulate("ct", "lewis"), "scenario must be a Scenario, got str"),
    (lambda: tc.closed_loop("ct", 5), "scenario must be a Scenario or None, got int"),
    (lambda: tc.Scenario.from_dict({1: 2}), "unknown section \\[1\\]"),
    (lambda: tc.get_law(3.5), "a law is a Law, a name or a number, got float"),
    (lambda: tc.mass_matrix(np.zeros(3), tc.ArmParams()), r"q must have shape \(2,\)"),
    (lambda: tc.mass_matrix(0.5, tc.ArmParams()), r"got shape \(\)"),
    (lambda: tc.forward_dynamics(np.zeros(2), np.zeros(3), np.zeros(2), tc.ArmParams()),
     r"dq must have shape"),
])
def test_wrong_types_and_shapes_are_parameter_errors(call, message):
    with pytest.raises(tc.ParameterError, match=message):
        call()


# -- model files beyond the reader's limits ------------------------------------------------

def test_an_oversize_integer_names_its_line(tmp_path):
    path = write(tmp_path, MODEL.replace("samples = 1000", "samples = " + "9" * 5001))
    with pytest.raises(tc.ParameterError, match=r"line \d+: a number of more than 100 digits"):
        tc.Scenario.from_toml(path)


@pytest.mark.parametrize("opening,closing", [("[", "]"), ("{a = ", "}")])
def test_deep_nesting_names_its_line(tmp_path, opening, closing):
    deep = opening * 50_000 + "1" + closing * 50_000
    path = write(tmp_path, MODEL.replace("tf = 10.0", f"tf = {deep}"))
    with pytest.raises(tc.ParameterError, match=r"line \d+: arrays or tables nested more than"):
        tc.Scenario.from_toml(path)


def test_a_file_that_never_ends_is_not_read_whole():
    with pytest.raises(tc.ParameterError, match="not a regular file"):
        tc.Scenario.from_toml("/dev/zero")


def test_a_large_file_is_not_read_whole(tmp_path):
    path = tmp_path / "big.toml"
    path.write_bytes(b"#" * (1025 * 1024))
    with pytest.raises(tc.ParameterError, match="larger than 1024 KiB"):
        tc.Scenario.from_toml(path)


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + MODEL.encode())
    assert tc.Scenario.from_toml(path) == tc.Scenario()


def test_an_empty_model_file_name_says_so():
    with pytest.raises(tc.ParameterError, match="no model file given"):
        tc.Scenario.from_file("")


def test_a_run_record_without_a_scenario_says_so(tmp_path):
    path = write(tmp_path, json.dumps({"laws": ["ct"], "status": "ok"}), "run.json")
    with pytest.raises(tc.ParameterError, match="run record has no 'scenario'"):
        tc.Scenario.from_file(path)


def test_limits_are_stated():
    assert modelfile.MAX_FILE_BYTES == 1 << 20 and modelfile.MAX_NESTING == 32


# -- partial [arm] and [model] ---------------------------------------------------------------

def test_a_partial_model_section_takes_the_rest_from_the_real_arm(tmp_path):
    text = MODEL.replace("[trajectory]", "[model]\nm2 = 1.5\n\n[trajectory]")
    text = text.replace("a1 = 1.0\n", "a1 = 0.9\n", 1)
    s = tc.Scenario.from_toml(write(tmp_path, text))
    assert s.arm == tc.ArmParams(a1=0.9)
    assert s.model == tc.ArmParams(a1=0.9, m2=1.5)
    # What is written back, as run.json does, is complete.
    assert s.to_dict()["model"] == {"m1": 1.0, "m2": 1.5, "a1": 0.9, "a2": 1.0, "g": 9.8}


def test_a_partial_arm_section_takes_the_rest_from_example_3_4_1(tmp_path):
    start, end = MODEL.index("[arm]"), MODEL.index("[trajectory]")
    text = MODEL[:start] + "[arm]\nm2 = 2.0\n\n" + MODEL[end:]
    assert tc.Scenario.from_toml(write(tmp_path, text)).arm == tc.ArmParams(m2=2.0)
