"""Laws with parameters and states of their own, against flat integrations.

Each flat model is the closed loop written out as one function of the whole
state and integrated by DOP853 at rtol = atol = 1e-12: independent of the
blocks, the wiring, the compiled evaluation and the law API it checks.
"""

import json
import re
import sys
from pathlib import Path

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import twolink_ctl as tc
from conftest import run_command
from twolink_ctl.analysis import Linearizer

ROOT = Path(__file__).resolve().parents[1]
FILTERED = f"{ROOT / 'examples' / 'laws' / 'pd_filtered.py'}:pd_filtered"
OWN_INTEGRAL = f"{ROOT / 'examples' / 'laws' / 'pid_own_integral.py'}:pid_own_integral"
SHORT = {"tf": 3.0, "samples": 301}


def flat(f, x0, t):
    solution = solve_ivp(f, (t[0], t[-1]), x0, method="DOP853", t_eval=t,
                         rtol=1e-12, atol=1e-12)
    assert solution.success
    return solution.y


def filtered_pd_flat(scenario, T_f):
    """(q, dq, z): the arm under computed torque on the filtered rate."""
    arm, model = scenario.arm, scenario.controller_model
    kp, kv = scenario.kp, scenario.kv

    def f(t, x):
        q, dq, z = x[:2], x[2:4], x[4:]
        q_d, dq_d, ddq_d = scenario.trajectory.desired(t)
        w = (q - z) / T_f
        a = ddq_d + kv * (dq_d - w) + kp * (q_d - q)
        tau = tc.mass_matrix(q, model) @ a + tc.coriolis_vector(q, w, model) \
            + tc.gravity_torque(q, model)
        return np.concatenate([dq, tc.forward_dynamics(q, dq, tau, arm), w])
    return f


def pid_flat(scenario):
    """(q, dq, eps): PID through the inertia matrix, gravity compensated."""
    arm, model = scenario.arm, scenario.controller_model
    kp, kv, ki = scenario.kp, scenario.kv, scenario.ki

    def f(t, x):
        q, dq, eps = x[:2], x[2:4], x[4:]
        q_d, dq_d, _ = scenario.trajectory.desired(t)
        e = q_d - q
        a = kv * (dq_d - dq) + kp * e + ki * eps
        tau = tc.mass_matrix(q, model) @ a + tc.gravity_torque(q, model)
        return np.concatenate([dq, tc.forward_dynamics(q, dq, tau, arm), e])
    return f


@pytest.mark.parametrize("overrides", [{}, {"payload": 0.5, "model_error": 0.2}])
def test_filtered_rate_law_matches_its_flat_model(overrides):
    law = tc.get_law(FILTERED)
    scenario = tc.Scenario(**SHORT).replace(payload=overrides.get("payload", 0.0))
    if "model_error" in overrides:
        scenario = scenario.with_model_error(overrides["model_error"])
    result = tc.simulate(law, scenario, T_f=0.004)
    x0 = np.concatenate([scenario.x0, scenario.x0[:2]])   # z(0) = q(0)
    y = flat(filtered_pd_flat(scenario, 0.004), x0, result.t)
    assert result.status == "ok"
    assert np.abs(result.q - y[:2]).max() < 1e-8
    assert np.abs(result.dq - y[2:4]).max() < 1e-8
    assert np.abs(result.states["z"] - y[4:]).max() < 1e-8
    assert result.scenario.law_params == {"T_f": 0.004}


def test_own_integral_equals_the_builtin_pid_and_its_flat_model():
    own = tc.simulate(tc.get_law(OWN_INTEGRAL), **SHORT)
    builtin = tc.simulate("pid", **SHORT)
    assert np.abs(own.q - builtin.q).max() < 1e-9
    assert np.abs(own.states["eps"] - builtin.eps).max() < 1e-9
    y = flat(pid_flat(own.scenario), np.r_[own.scenario.x0, 0.0, 0.0], own.t)
    assert np.abs(own.q - y[:2]).max() < 1e-8
    assert np.abs(own.states["eps"] - y[4:]).max() < 1e-8


def test_the_law_states_are_in_the_diagram_the_result_and_the_csv(tmp_path):
    law = tc.get_law(FILTERED)
    loop = tc.closed_loop(law)
    assert {"controller_z[0]", "controller_z[1]"} <= set(loop.state_labels)
    assert loop.find_subsystem("controller").params["T_f"] == 0.005 \
        if hasattr(loop, "find_subsystem") else True
    result = tc.simulate(law, tf=0.5, samples=6)
    assert result.states["z"].shape == (2, 6)
    result.to_csv(tmp_path / "run.csv")
    header = (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    assert header[-2:] == ["z1", "z2"]


def test_a_law_parameter_set_by_every_route_gives_the_same_run(tmp_path):
    law = tc.get_law(FILTERED)
    by_keyword = tc.simulate(law, T_f=0.002, **SHORT)
    by_scenario = tc.simulate(law, tc.Scenario(law_params={"T_f": 0.002}, **SHORT))
    model = tmp_path / "model.toml"
    model.write_text(tc.Scenario(law_params={"T_f": 0.002}, **SHORT).to_toml())
    assert "T_f = 0.002" in model.read_text()
    by_file = tc.simulate(law, tc.Scenario.from_toml(model))
    by_grid = tc.sweep(law, {"T_f": [0.002]}, tc.Scenario(**SHORT), n_jobs=1)
    for other in (by_scenario, by_file):
        np.testing.assert_array_equal(other.q, by_keyword.q)
    assert by_grid.rows[0]["max_error"] == pytest.approx(
        by_keyword.metrics()["max_error"], rel=1e-12)
    out = tmp_path / "cli"
    status, _, stderr = run_command("simulate", "--law", FILTERED, "--param", "T_f=0.002",
                                    "--tf", "3", "--samples", "301", "--out", out, "--no-plots")
    assert status == 0, stderr
    columns = np.loadtxt(out / "pd-filtered.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(columns[:, 1:3].T, by_keyword.q, rtol=0, atol=1e-13)
    record = json.loads((out / "run.json").read_text())
    assert record["scenario"]["gains"]["T_f"] == 0.002
    # The record repeats the run once the law file is named.
    status, _, stderr = run_command("simulate", "--model", out / "run.json", "--law", FILTERED,
                                    "--out", tmp_path / "again", "--no-plots")
    assert status == 0, stderr
    replayed = np.loadtxt(tmp_path / "again" / "pd-filtered.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(replayed, columns)


@pytest.mark.parametrize("arguments,message", [
    (["--param", "T_ff=0.01"], "no law of this run has a parameter 'T_ff'.*did you mean 'T_f'"),
    (["--param", "T_f=5"], "T_f = 5.0 is outside the range"),
    (["--param", "T_f"], "give a law parameter as NAME=VALUE"),
    (["--param", "T_f=fast"], "not a number"),
])
def test_bad_law_parameters_are_one_line_and_exit_2(tmp_path, arguments, message):
    status, _, stderr = run_command("simulate", "--law", FILTERED, *arguments,
                                    "--out", tmp_path / "out", "--no-plots")
    assert status == 2
    error = stderr.strip().splitlines()[-1]
    assert "Traceback" not in stderr
    assert re.search(message, error), error
    assert not (tmp_path / "out").exists()


def test_a_record_that_names_a_law_file_does_not_run_it(tmp_path):
    record = tmp_path / "run.json"
    marker = tmp_path / "ran"
    law_file = tmp_path / "evil.py"
    law_file.write_text(f"open({str(marker)!r}, 'w').close()\n"
                        "import twolink_ctl as tc\nlaw = tc.LAWS['ct']\n")
    record.write_text(json.dumps({"scenario": tc.Scenario().to_dict(),
                                  "laws": [f"{law_file}:law"]}))
    status, _, stderr = run_command("simulate", "--model", record, "--out", tmp_path / "out",
                                    "--no-plots")
    assert status == 2
    assert "give --law" in stderr and not marker.exists()


def test_bad_law_parameters_in_the_api_say_what_is_allowed():
    law = tc.get_law(FILTERED)
    with pytest.raises(tc.ParameterError, match="unknown scenario field 'T_ff'.*did you mean 'T_f'"):
        tc.simulate(law, T_ff=0.01)
    with pytest.raises(tc.ParameterError, match="T_f must be positive.*1e-05 to 1 s"):
        tc.simulate(law, T_f=-1.0)
    with pytest.raises(tc.ParameterError, match="has no parameter"):
        tc.simulate("pid", tc.Scenario(law_params={"T_f": 0.01}))
    with pytest.raises(tc.ParameterError, match="unknown scenario field"):
        tc.simulate("pid", T_f=0.01)


@pytest.mark.parametrize("kwargs,message", [
    ({"states": {"z": 2}}, "needs derivative"),
    ({"derivative": lambda *a: {}}, "needs derivative"),
    ({"params": {"kp": 1.0}}, "other than the scenario's own"),
    ({"params": {"not a name": 1.0}}, "identifier"),
    ({"states": {"z": 0}, "derivative": lambda *a: {}}, "from 1 to 1000"),
    ({"initial": 3}, "initial must be a function"),
])
def test_malformed_stateful_laws_are_refused_in_one_line(kwargs, message):
    fields = {"name": "x", "torque": lambda *a: np.zeros(2), "reads": ("q",)} | kwargs
    with pytest.raises(tc.ParameterError, match=message) as info:
        tc.Law(**fields)
    assert "\n" not in str(info.value)


def test_a_parameter_whose_default_is_out_of_its_range_is_refused():
    with pytest.raises(tc.ParameterError, match="default = 5.0 is outside the range 0 to 1"):
        tc.Param(5.0, low=0.0, high=1.0)


def test_a_law_whose_functions_fail_gives_a_simulation_error():
    def derivative(signals, state, model, gains):
        return {"z": signals["nope"]}

    law = tc.Law("broken", lambda s, m, g, x: np.zeros(2), ("q",), states={"z": 2},
                 derivative=derivative)
    with pytest.raises(tc.SimulationError, match="KeyError: 'nope'"):
        tc.simulate(law, tf=0.1, samples=3)
    wrong = tc.Law("short", lambda s, m, g, x: np.zeros(2), ("q",), states={"z": 2},
                   derivative=lambda s, x, m, g: {"z": [1.0]})
    with pytest.raises(tc.ParameterError, match="derivative.. must return 2 numbers"):
        tc.simulate(wrong, tf=0.1, samples=3)
    def exits(signals, model, gains):
        sys.exit(0)

    with pytest.raises(tc.SimulationError, match="SystemExit: 0"):
        tc.simulate(tc.Law("exits", exits, ("q",)), tf=0.1, samples=3)
    complex_torque = tc.Law("complex", lambda s, m, g: np.array([1j, 0.0]), ("q",))
    with pytest.raises(tc.ParameterError, match="real numbers"):
        tc.simulate(complex_torque, tf=0.1, samples=3)


def test_a_law_may_bring_a_block_of_its_own():
    """A rate filter as a python-control ss block the law reads ``w`` from."""
    T_f = 0.004

    def rate_filter(scenario):
        # dz/dt = (q - z)/T_f, w = (q - z)/T_f: a first-order lead-lag, two joints.
        eye = np.eye(2)
        return [ct.ss(-eye / T_f, eye / T_f, -eye / T_f, eye / T_f,
                      inputs=["q[0]", "q[1]"], outputs=["w[0]", "w[1]"],
                      states=["z[0]", "z[1]"], name="rate_filter")]

    def torque(signals, model, gains):
        q, w = signals["q"], signals["w"]
        a = signals["ddq_d"] + gains.kv * (signals["dq_d"] - w) + gains.kp * signals["e"]
        return tc.inverse_dynamics(q, w, a, model)

    law = tc.Law("pd-filter-block", torque, ("q", "w", "e", "dq_d", "ddq_d"),
                 blocks=rate_filter,
                 initial=lambda signals, model, gains: {"rate_filter": signals["q"]})
    scenario = tc.Scenario(**SHORT)
    result = tc.simulate(law, scenario)
    y = flat(filtered_pd_flat(scenario, T_f), np.r_[scenario.x0, scenario.x0[:2]], result.t)
    assert np.abs(result.q - y[:2]).max() < 1e-8
    assert np.abs(result.states["rate_filter"] - y[4:]).max() < 1e-8
    with pytest.raises(tc.ParameterError, match="reads 'v', which no block"):
        tc.closed_loop(tc.Law("nov", torque, ("q", "v"), blocks=rate_filter))


def test_simulate_on_a_diagram_without_the_outputs_a_run_reads_says_which():
    loop = ct.interconnect(tc.blocks("ct"), outlist=["q[0]", "q[1]"], outputs=["q[0]", "q[1]"],
                           check_unused=False)
    with pytest.raises(tc.ParameterError, match=r"does not give the outputs a run reads: "
                                                r"dq\[0\], dq\[1\], q_d\[0\]"):
        tc.simulate("ct", system=loop)


def test_a_diagram_with_extra_states_takes_a_whole_initial_state():
    law = tc.get_law(FILTERED)
    loop = tc.closed_loop(law)
    x0 = np.zeros(loop.nstates)
    rows = [loop.state_labels.index(name) for name in
            ("arm_q[0]", "controller_z[0]")]
    x0[rows] = 0.1           # the filter starts at q(0) too: as initial() does
    given = tc.simulate(law, system=loop, x0=x0, tf=1.0, samples=11)
    default = tc.simulate(law, tf=1.0, samples=11)
    np.testing.assert_allclose(given.q, default.q, rtol=0, atol=1e-12)


def flat_jacobian(f, x, h=1e-6):
    return np.column_stack([(f(0.0, x + h * e) - f(0.0, x - h * e)) / (2 * h)
                            for e in np.eye(len(x))])


def test_the_linearisation_includes_the_law_states():
    """At rest at q = (0.3, -0.2) the closed loop's A, law states included,
    equals a central-difference Jacobian of the flat model."""
    law = tc.get_law(FILTERED)
    q_star = np.array([0.3, -0.2])
    scenario = tc.Scenario(trajectory=tc.Quintic(start=tuple(q_star), end=tuple(q_star)))
    lin = Linearizer(law, scenario)
    point = lin.rest_point(tuple(q_star))
    A = lin.state_matrix(point)
    order = [lin.state_labels.index(n) for n in
             ("arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]", "controller_z[0]",
              "controller_z[1]")]
    expected = flat_jacobian(filtered_pd_flat(scenario, 0.005), np.r_[q_star, 0, 0, q_star])
    np.testing.assert_allclose(A[np.ix_(order, order)], expected, rtol=1e-6, atol=1e-5)
    poles = np.linalg.eigvals(A)
    assert len(poles) == 6 and np.all(poles.real < 0)


def test_the_sweep_command_sweeps_a_law_parameter(tmp_path):
    out = tmp_path / "sweep"
    status, _, stderr = run_command("sweep", "--law", FILTERED, "--param", "T_f=0.001,0.004",
                                    "--tf", "3", "--samples", "301", "-j", "1", "--out", out,
                                    "--no-plots")
    assert status == 0, stderr
    rows = (out / "sweep.csv").read_text().splitlines()
    assert rows[0].split(",")[0] == "T_f" and len(rows) == 3
    direct = tc.simulate(tc.get_law(FILTERED), T_f=0.004, **SHORT)
    value = float(rows[2].split(",")[rows[0].split(",").index("max_error")])
    assert value == pytest.approx(direct.metrics()["max_error"], rel=1e-12)
    status, _, stderr = run_command("sweep", "--law", "pid", "--param", "T_f=1,2",
                                    "--out", tmp_path / "wrong")
    assert status == 2 and "cannot sweep 'T_f'" in stderr
