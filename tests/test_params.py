"""Parameters through python-control's params: one diagram, other gains and arms."""

import threading

import control as ct
import numpy as np
import pytest

import twolink_ctl as tc
from twolink_ctl.simulation import initial_state

T = np.linspace(0.0, 3.0, 301)
# LSODA: python-control's own evaluation is the slow side, and LSODA needs the
# fewest calls (the default solver, see tests/benchmarks).
SOLVER = {"solve_ivp_method": "LSODA", "solve_ivp_kwargs": {"rtol": 1e-11, "atol": 1e-11}}


def response(law, params):
    system = tc.closed_loop(law)
    x0 = initial_state(system, tc.Scenario())
    return ct.input_output_response(system, T, 0, x0, params=params, **SOLVER)


@pytest.mark.parametrize("law,override", [
    ("pid", {"ki": 100.0}), ("pid", {"kp": 64.0}), ("pd-gravity", {"kv": 12.0}),
    ("ct", {"m2": 1.6}), ("ct-gravity", {"a1": 0.8}), ("ct", {"model_m2": 1.3}),
    ("pd", {"kp": 300.0, "g": 9.81}),
])
def test_params_give_what_a_rebuilt_diagram_gives(law, override):
    via_params = response(law, override)
    rebuilt = tc.simulate(law, tf=3.0, samples=301, method="LSODA", rtol=1e-11, atol=1e-11,
                          **override)
    labels = list(via_params.output_labels)
    for name, signal in (("q", rebuilt.q), ("tau", rebuilt.tau)):
        rows = [labels.index(f"{name}[{i}]") for i in (0, 1)]
        np.testing.assert_allclose(via_params.outputs[rows], signal, rtol=0, atol=1e-12)


def test_a_changed_arm_parameter_changes_what_the_controller_believes_too():
    """Without a [model], the controller knows the real arm, also under params."""
    exact = response("ct", {"m2": 1.6})
    mismatch = response("ct", {"m2": 1.6, "model_m2": 1.0})
    labels = list(exact.output_labels)
    rows = [labels.index(f"e[{i}]") for i in (0, 1)]
    late = T > 2.8  # the closed-form error is below 1e-10 rad here
    assert np.abs(exact.outputs[rows][:, late]).max() < 1e-10      # still exact
    assert np.abs(mismatch.outputs[rows][:, late]).max() > 1e-5    # now it is not


def test_scenario_params_list_every_number_the_blocks_read():
    p = tc.scenario_params(tc.Scenario(model=tc.ArmParams(m1=2.0), ki=10.0))
    assert p["ki"] == 10.0 and p["model_m1"] == 2.0 and p["m1"] == 1.0
    assert isinstance(p["trajectory"], tc.Sinusoid)
    assert tc.closed_loop("pid", tc.Scenario(ki=10.0)).params["ki"] == 10.0


SCENARIOS_OF_ONE_STRUCTURE = [
    tc.Scenario(), tc.Scenario(ki=50.0, kp=81.0), tc.Scenario(arm=tc.ArmParams(m2=1.7, payload=0.3)),
    tc.Scenario(trajectory=tc.Quintic(end=(0.4, -0.2), duration=1.0)),
    tc.Scenario(arm=tc.ArmParams(viscous=(0.2, 0.1), coulomb=(0.05, 0.0))),
]
OTHER_STRUCTURES = [
    tc.Scenario(model=tc.ArmParams(m2=0.8)), tc.Scenario(tau_max=(60.0, 25.0)),
    tc.Scenario(tau_max=(60.0, 25.0), anti_windup="clamp"),
    tc.Scenario(tau_max=(60.0, 25.0), anti_windup="backcalc", backcalc_gain=0.3),
]


def test_runs_one_after_another_give_what_a_diagram_of_their_own_gives():
    """simulate keeps one compiled loop per law and structure: the numbers of
    each run, and nothing of the run before, decide its result."""
    short = {"tf": 1.5, "samples": 151}
    failures = []

    def runs():   # in a thread of its own: the loops it keeps start empty
        for scenario in (OTHER_STRUCTURES + SCENARIOS_OF_ONE_STRUCTURE) * 2:
            scenario = scenario.replace(**short)
            kept = tc.simulate("pid", scenario)
            own = tc.simulate("pid", scenario, system=tc.closed_loop("pid", scenario))
            if not (np.array_equal(kept.q, own.q) and np.array_equal(kept.tau, own.tau)
                    and kept.nfev == own.nfev):
                failures.append(scenario)

    worker = threading.Thread(target=runs)
    worker.start()
    worker.join()
    assert not failures


class _Torque:
    """A law's torque as a callable object that compares by value (so not hashable)."""

    def __init__(self, scale):
        self.scale = scale

    def __eq__(self, other):
        return isinstance(other, _Torque) and other.scale == self.scale

    def __call__(self, signals, model, gains):
        return self.scale * tc.LAWS["pd"].torque(signals, model, gains)


def test_a_law_with_an_unhashable_torque_still_runs():
    law = tc.Law("scaled-pd", _Torque(1.0), reads=("q", "e", "de"))
    result = tc.simulate(law, tf=1.0, samples=11)
    np.testing.assert_array_equal(result.q, tc.simulate("pd", tf=1.0, samples=11).q)
