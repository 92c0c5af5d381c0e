"""The compiled evaluation computes what python-control's own evaluation computes.

Every comparison is against python-control evaluating the same diagram
(``system.dynamics``, ``system.output``, ``control.input_output_response``):
the compiled evaluation must agree to 1e-12, for the package's diagrams
(every registered law), for diagrams users build from ``ss``,
``summing_junction`` and ``nlsys`` blocks, with ``params``, and it must fall
back, with one warning, where it cannot order the blocks.
"""

import json
import re
from pathlib import Path

import control as ct
import numpy as np
import pytest

import twolink_ctl as tc
from twolink_ctl.compiled import (CallCounter, EvaluationFallbackWarning, compile_system,
                                  declare_block)

TIGHT = {"rtol": 1e-12, "atol": 1e-12}
SOLVER = {"solve_ivp_method": "DOP853", "solve_ivp_kwargs": {"rtol": 1e-10, "atol": 1e-10}}


def random_points(system, rng, n=5):
    """`n` (t, x, u) with angles and rates of the size the arm sees, and more."""
    for _ in range(n):
        yield (rng.uniform(0, 10), rng.uniform(-2, 2, system.nstates),
               rng.uniform(-3, 3, system.ninputs))


def assert_same_evaluation(system, rng, params=None):
    compiled = compile_system(system)
    assert compiled.fallback_reason is None
    for t, x, u in random_points(system, rng):
        np.testing.assert_allclose(compiled.dynamics(t, x, u, params),
                                   system.dynamics(t, x, u, params), **TIGHT)
        np.testing.assert_allclose(compiled.output(t, x, u, params),
                                   system.output(t, x, u, params), **TIGHT)
    return compiled


def assert_same_response(system, timepts, x0, inputs=0.0, params=None):
    """compiled vs python-control: same states, outputs, inputs and labels."""
    reference = ct.input_output_response(system, timepts, inputs, x0, params, **SOLVER)
    counter = CallCounter()
    response = compile_system(system).input_output_response(
        timepts, inputs, x0, params, rhs_counter=counter, **SOLVER)
    np.testing.assert_allclose(response.states, reference.states, **TIGHT)
    np.testing.assert_allclose(response.outputs, reference.outputs, **TIGHT)
    np.testing.assert_allclose(response.inputs, reference.inputs, **TIGHT)
    assert response.output_labels == reference.output_labels
    assert response.state_labels == reference.state_labels
    assert counter.calls > 0
    return response


def sources_come_first(compiled):
    """Every block with direct feed-through comes after every block it reads."""
    system = compiled.system
    position = {name: i for i, name in enumerate(compiled.order)}
    for reader in system.syslist:
        inputs = slice(system.input_offset[system.syslist.index(reader)],
                       system.input_offset[system.syslist.index(reader)] + reader.ninputs)
        if reader.ninputs == 0 or reader.nstates and (
                reader.outfcn is None or isinstance(reader, ct.StateSpace)
                and not np.any(reader.D)):
            continue
        for source in system.syslist:
            start = system.output_offset[system.syslist.index(source)]
            if np.any(system.connect_map[inputs, start:start + source.noutputs]):
                assert position[source.name] < position[reader.name]


# -- the package's diagrams -----------------------------------------------------

@pytest.mark.parametrize("law", list(tc.LAWS))
def test_every_law_evaluates_as_python_control_does(law, rng):
    system = tc.closed_loop(law)
    compiled = assert_same_evaluation(system, rng)
    assert sorted(compiled.order) == sorted(s.name for s in system.syslist)
    sources_come_first(compiled)


def test_each_block_is_evaluated_once_per_call():
    """python-control evaluates every block until the signals settle; here, once."""
    counters = {}
    parts = tc.blocks("pid")
    for part in parts:
        if not isinstance(part, ct.StateSpace):
            counters[part.name] = counter = CallCounter()
            if part.outfcn is not None:
                part.outfcn = counter.wrap(part.outfcn)
            if part.nstates:
                part.updfcn = counter.wrap(part.updfcn)
            traits = part.evaluation_traits   # the functions on floats, counted too
            declare_block(part, feedthrough=traits.feedthrough, vectorized=traits.vectorized,
                          **{f"{kind}_entries": counter.wrap(function)
                             for kind in ("output", "update")
                             if (function := getattr(traits, f"{kind}_entries"))})
    system = ct.interconnect(parts, outlist=tc.signals.indexed("q"), check_unused=False)
    compiled = compile_system(system)
    compiled.dynamics(0.3, np.linspace(0.1, 0.6, system.nstates))
    assert {name: c.calls for name, c in counters.items()} == \
        {"trajectory": 1, "controller": 1, "arm": 1}
    compiled.output(0.3, np.linspace(0.1, 0.6, system.nstates))
    # The outputs are the arm's states: no block is called for them.
    assert {name: c.calls for name, c in counters.items()} == \
        {"trajectory": 1, "controller": 1, "arm": 1}


def test_a_discrete_time_diagram_is_left_to_python_control():
    delay = ct.ss(0.5, 1.0, 1.0, 0.0, dt=0.1, inputs="u", outputs="y", name="delay")
    gain = ct.ss([], [], [], 2.0, dt=0.1, inputs="y", outputs="u2", name="gain")
    system = ct.interconnect([delay, gain], inplist="u", outlist="u2", name="discrete")
    with pytest.warns(EvaluationFallbackWarning, match="discrete-time"):
        compiled = compile_system(system)
    np.testing.assert_allclose(compiled.dynamics(0.0, [1.0], [2.0]),
                               system.dynamics(0.0, [1.0], [2.0]), **TIGHT)


@pytest.mark.parametrize("law", list(tc.LAWS))
def test_every_law_with_params_changing_a_gain_and_an_arm_parameter(law, rng):
    system = tc.closed_loop(law)
    # The real arm's m2 changes, the controller's model keeps its own.  The
    # adaptive law's gains are its own parameters (kd, lam), not Kp, Kv.
    gains = {"kd": 40.0, "lam": 3.0} if law == "adaptive" else {"kp": 49.0, "kv": 11.0}
    changes = (gains, {"m2": 1.7, "model_m2": 1.0})
    for params in changes + ({**changes[0], **changes[1]},):
        assert_same_evaluation(system, rng, params)
    compiled = compile_system(system)
    t, x, u = next(random_points(system, rng))
    for params in changes:  # each changes the result, or the comparison proves little
        assert np.max(np.abs(compiled.dynamics(t, x, u, params)
                             - compiled.dynamics(t, x, u))) > 1e-3


@pytest.mark.parametrize("law", list(tc.LAWS))
def test_every_law_simulates_as_python_control_does(law):
    system = tc.closed_loop(law)
    x0 = np.zeros(system.nstates)
    x0[:4] = (0.3, -0.2, 0.5, 0.0)
    assert_same_response(system, np.linspace(0, 1.0, 51), x0,
                         params={"kp": 64.0, "m2": 1.3, "model_m2": 1.0})


def test_simulate_counts_the_right_hand_side_calls_of_its_solver():
    # The same solver on the same right-hand side takes the same steps: a
    # count made around python-control's own evaluation must agree.
    system = tc.closed_loop("pid")
    calls = CallCounter()
    counted = ct.nlsys(calls.wrap(system.updfcn), system.outfcn, states=system.state_labels,
                       inputs=0, outputs=system.output_labels, name="counted")
    x0 = tc.simulation.initial_state(system, tc.Scenario())
    timepts = np.linspace(0.0, 2.0, 201)
    ct.input_output_response(counted, timepts, 0.0, x0, **SOLVER)
    result = tc.simulate("pid", tf=2.0, samples=201, method="DOP853", rtol=1e-10, atol=1e-10)
    assert result.nfev == calls.calls


def test_the_nlsys_linearises_as_the_diagram_does():
    system = tc.closed_loop("pid", reference="input")
    x0 = np.array([0.1, -0.3, 0.2, 0.1, 0.01, 0.0])
    u0 = np.linspace(0.1, 0.6, system.ninputs)
    for params in (None, {"ki": 300.0, "m2": 2.0}):
        fast = ct.linearize(compile_system(system).nlsys(), x0, u0, params=params)
        plain = ct.linearize(system, x0, u0, params=params)
        for name in "ABCD":
            np.testing.assert_allclose(getattr(fast, name), getattr(plain, name), **TIGHT)


# -- diagrams users build ---------------------------------------------------------

def gravity_compensation():
    """A user's static nlsys: ``scale * G(q)`` for the arm in ``params``."""
    def output(t, x, u, params):
        arm = tc.ArmParams(**{k: params[k] for k in ("m1", "m2", "a1", "a2", "g")})
        return params["scale"] * tc.gravity_torque(u, arm)

    return ct.nlsys(None, output, inputs=tc.signals.indexed("q"),
                    outputs=tc.signals.indexed("tau_g"), name="gravity",
                    params={"scale": 1.0, **tc.ArmParams().to_dict()})


def user_diagram():
    r"""PD through a lead filter (an ``ss`` with D != 0), damping and gravity.

        q_ref --> (+) -- e --> [lead: ss] -- tau_pd --> (+) -- tau --> [arm] --+-- q, dq
                   ^ -q                    tau_d, tau_g ^                       |
                   +-------------------------------------------------------------+
    """
    eye, zero = np.eye(2), np.zeros((2, 2))
    lead = ct.ss(-5 * eye, eye, 40 * eye, 30 * eye, inputs=tc.signals.indexed("e"),
                 outputs=tc.signals.indexed("tau_pd"), name="lead")
    damping = ct.ss(zero, zero, zero, -6 * eye, inputs=tc.signals.indexed("dq"),
                    outputs=tc.signals.indexed("tau_d"), name="damping")
    error = ct.summing_junction(["q_ref", "-q"], "e", dimension=2, name="error")
    torque = ct.summing_junction(["tau_pd", "tau_d", "tau_g"], "tau", dimension=2,
                                 name="torque")
    parts = [lead, error, torque, tc.arm_system(), damping, gravity_compensation()]
    labels = tc.signals.indexed
    return ct.interconnect(parts, inplist=labels("q_ref"), inputs=labels("q_ref"),
                           outlist=labels("q") + labels("tau") + labels("e"),
                           outputs=labels("q") + labels("tau") + labels("e"), name="user")


def test_a_user_diagram_with_ss_and_summing_junctions(rng):
    system = user_diagram()
    compiled = assert_same_evaluation(system, rng)
    sources_come_first(compiled)
    # The arm and the filter's state come first, the torque sum last.
    assert compiled.order.index("torque") > compiled.order.index("lead") > \
        compiled.order.index("error")


def test_a_user_diagram_with_params_changing_a_gain_and_an_arm_parameter(rng):
    system = user_diagram()
    params = {"scale": 0.8, "m2": 1.6}
    assert_same_evaluation(system, rng, params)
    timepts = np.linspace(0.0, 1.0, 51)
    # A ramp: an input python-control interpolates without kinks.
    reference = np.vstack((0.2 * timepts, 0.1 - 0.3 * timepts))
    x0 = np.concatenate(([0.1, 0.0, 0.0, 0.0], np.zeros(2)))
    changed = assert_same_response(system, timepts, x0, reference, params)
    default = assert_same_response(system, timepts, x0, reference)
    assert np.max(np.abs(changed.outputs - default.outputs)) > 1e-3


def test_a_nested_diagram_is_a_block_of_its_own(rng):
    inner = user_diagram()
    outer = ct.interconnect(
        [inner, ct.ss([], [], [], 0.5 * np.eye(2), inputs=tc.signals.indexed("r"),
                      outputs=tc.signals.indexed("q_ref"), name="prefilter")],
        inplist=tc.signals.indexed("r"), outlist=tc.signals.indexed("q"), name="outer",
        check_unused=False)
    assert_same_evaluation(outer, rng)


# -- the written functions ----------------------------------------------------------

def test_the_source_is_the_diagram_written_out_in_execution_order():
    compiled = compile_system(tc.closed_loop("pid"))
    rhs = compiled.source.split("\n\n")[0]
    # One line per block called, in the sorted order, the arm's update
    # last; the errors are the summing junctions' differences, written
    # where they are read, and the integrator is folded into the result.
    calls = [line.rsplit("# block ", 1)[1] for line in rhs.splitlines() if "# block" in line]
    assert calls == ["'trajectory'", "'controller'", "'arm'"]
    assert compiled.order.index("trajectory") < compiled.order.index("controller")
    assert "z6 - z2" in rhs and "array(" in rhs


def test_a_block_declared_on_floats_is_called_on_floats(rng):
    """entries functions are used, and get tuples of floats; the rest get arrays."""
    seen = {}

    def on_floats(t, x, u, params):
        seen["floats"] = (type(x), type(u))
        return (-params["k"] * u[0],)

    def on_arrays(t, x, u, params):
        seen["arrays"] = type(u)
        return -params["k"] * u

    plant = ct.ss(-1.0, 1.0, 1.0, 0.0, inputs="u", outputs="y", name="plant")
    gain = declare_block(ct.nlsys(None, on_arrays, inputs="y", outputs="u", name="gain",
                                  params={"k": 2.0}), feedthrough=True, output_entries=on_floats)
    system = ct.interconnect([plant, gain], outlist="y", name="declared_floats")
    compiled = compile_system(system)
    np.testing.assert_array_equal(compiled.dynamics(0.0, [0.5]), system.dynamics(0.0, [0.5], []))
    assert seen["floats"] == (tuple, tuple)
    assert "arrays" in seen     # python-control's own evaluation called the array one
    undeclared = ct.interconnect([plant, ct.nlsys(None, on_arrays, inputs="y", outputs="u",
                                                  name="gain", params={"k": 2.0})],
                                 outlist="y", name="arrays")
    seen.clear()
    compile_system(undeclared).dynamics(0.0, [0.5])
    assert seen == {"arrays": np.ndarray}


def test_any_block_name_is_only_a_comment_in_the_source():
    plant = ct.ss(-1.0, 1.0, 1.0, 0.0, inputs="u", outputs="y", name="plant")
    gain = ct.nlsys(None, lambda t, x, u, params: -2.0 * u, inputs="y", outputs="u",
                    name="gain\nraise SystemExit")
    system = ct.interconnect([plant, gain], outlist="y", name="odd_names")
    compiled = compile_system(system)
    assert "# block 'gain\\nraise SystemExit'" in compiled.source
    np.testing.assert_array_equal(compiled.dynamics(0.0, [0.5]), system.dynamics(0.0, [0.5], []))


def test_a_block_returning_the_wrong_number_of_values_is_named():
    plant = ct.ss(-1.0, 1.0, 1.0, 0.0, inputs="u", outputs="y", name="plant")
    wrong = ct.nlsys(None, lambda t, x, u, params: [1.0, 2.0, 3.0], inputs="y", outputs="u",
                     name="wrong")
    system = ct.interconnect([plant, wrong], outlist="y", name="wrong_size")
    with pytest.raises(ValueError, match="block 'wrong' returned 3 values, expected 1"):
        compile_system(system).dynamics(0.0, [0.5])


def random_diagram(rng, variant):
    """A loop of random blocks of every kind the compiled evaluation meets.

    A MIMO plant (``ss``, D = 0, random C: its outputs are not folded), an
    error junction, a static ``ss`` gain (random D, or +-1 or 2.5 times the
    identity), a static ``nlsys`` (three forms of output: an array, a list,
    one reading ``params``), a stateful ``nlsys`` filter with an output
    function (declared or of unknown feed-through) and a three-term sum
    with an external disturbance.
    """
    n = int(rng.integers(1, 4))
    def labels(base):
        return [f"{base}[{i}]" for i in range(n)]

    plant = ct.ss(rng.normal(size=(3, 3)) - 3 * np.eye(3), rng.normal(size=(3, n)),
                  rng.normal(size=(n, 3)), np.zeros((n, n)), inputs=labels("u"),
                  outputs=labels("y"), name="plant")
    gain_matrix = rng.normal(size=(n, n)) if variant % 2 else \
        rng.choice([1.0, -1.0, 2.5]) * np.eye(n)
    gain = ct.ss([], [], [], gain_matrix, inputs=labels("e"), outputs=labels("v"), name="gain")
    static = [lambda t, x, u, params: np.tanh(u) * params["s"] + np.sin(t),
              lambda t, x, u, params: list(u**3 - u),
              lambda t, x, u, params: u * np.cos(t) + params["s"]][variant % 3]
    shaping = ct.nlsys(None, static, inputs=labels("v"), outputs=labels("w"), name="shaping",
                       params={"s": 0.7})
    filter_ = ct.nlsys(lambda t, x, u, params: -2.0 * x + u, lambda t, x, u, params: 1.5 * x,
                       states=n, inputs=labels("w"), outputs=labels("p"), name="filter")
    if variant % 2 == 0:
        declare_block(filter_, feedthrough=False)
    parts = [plant, ct.summing_junction(["r", "-y"], "e", dimension=n, name="error"), gain,
             shaping, filter_, ct.summing_junction(["p", "v", "-d"], "u", dimension=n,
                                                   name="sum")]
    return ct.interconnect(parts, inplist=labels("r") + labels("d"),
                           inputs=labels("r") + labels("d"),
                           outlist=labels("y") + labels("u") + labels("e"),
                           name=f"random{variant}", check_unused=False)


@pytest.mark.parametrize("variant", range(6))
def test_random_diagrams_evaluate_and_simulate_as_python_control_does(variant):
    rng = np.random.default_rng(100 + variant)
    system = random_diagram(rng, variant)
    compiled = compile_system(system)
    assert compiled.fallback_reason is None
    for t, x, u in random_points(system, rng):
        for params in (None, {"s": 1.3}):
            # Three-term sums may round differently in the last bit.
            np.testing.assert_allclose(compiled.dynamics(t, x, u, params),
                                       system.dynamics(t, x, u, params), rtol=1e-13,
                                       atol=1e-13)
            np.testing.assert_allclose(compiled.output(t, x, u, params),
                                       system.output(t, x, u, params), rtol=1e-13,
                                       atol=1e-13)
    timepts = np.linspace(0.0, 0.5, 26)
    # Smooth inputs: random ones would kink at every sample and cost the
    # solver (and python-control's own evaluation, the slow side) dearly.
    inputs = rng.normal(size=(system.ninputs, 1)) * np.cos(3.0 * timepts)
    reference = ct.input_output_response(system, timepts, inputs, 0.0, **SOLVER)
    response = compile_system(system).input_output_response(timepts, inputs, 0.0, **SOLVER)
    np.testing.assert_allclose(response.outputs, reference.outputs, rtol=1e-9, atol=1e-9)


# -- what cannot be ordered ---------------------------------------------------------

def saturating_loop():
    """y = clip(r - y): an algebraic loop python-control's iteration settles."""
    limit = ct.nlsys(None, lambda t, x, u, params: np.clip(u, -1.0, 1.0), inputs="v",
                     outputs="y", name="limit")
    junction = ct.summing_junction(["r", "-y"], "v", name="junction")
    plant = ct.ss(-1.0, 1.0, 1.0, 0.0, inputs="y", outputs="z", name="plant")
    return ct.interconnect([limit, junction, plant], inplist="r", outlist=["y", "z"],
                           name="saturating")


def test_an_algebraic_loop_falls_back_to_python_control_with_a_note():
    system = saturating_loop()
    with pytest.warns(EvaluationFallbackWarning, match=r"algebraic loop .*limit.*junction"):
        compiled = compile_system(system)
    assert "algebraic loop" in compiled.fallback_reason and compiled.order == ()
    for r in (5.0, 2.5, -3.0):  # saturated: python-control's iteration settles
        np.testing.assert_allclose(compiled.output(0.0, [0.2], [r]),
                                   system.output(0.0, [0.2], [r]), **TIGHT)
        np.testing.assert_allclose(compiled.dynamics(0.0, [0.2], [r]),
                                   system.dynamics(0.0, [0.2], [r]), **TIGHT)
    timepts = np.linspace(0.0, 2.0, 21)
    with pytest.warns(EvaluationFallbackWarning):
        assert_same_response(system, timepts, [0.0], 3.0 + np.sin(timepts))


def unknown_plant():
    """A stateful nlsys with an output function: its feed-through is not known."""
    return ct.nlsys(lambda t, x, u, params: -x + u, lambda t, x, u, params: 2.0 * x,
                    states=1, inputs="u", outputs="y", name="plant")


def unknown_loop(plant):
    gain = ct.nlsys(None, lambda t, x, u, params: -3.0 * u, inputs="y", outputs="u",
                    name="gain")
    return ct.interconnect([plant, gain], outlist=["y", "u"], name="unknown")


def test_a_loop_through_a_block_of_unknown_feed_through_falls_back_with_a_note(rng):
    system = unknown_loop(unknown_plant())
    with pytest.warns(EvaluationFallbackWarning, match="cannot tell whether block 'plant'"):
        compiled = compile_system(system)
    np.testing.assert_allclose(compiled.dynamics(0.0, [0.7]), system.dynamics(0.0, [0.7], []),
                               **TIGHT)
    # Declared, the same diagram is ordered: the plant first.
    system = unknown_loop(declare_block(unknown_plant(), feedthrough=False))
    compiled = assert_same_evaluation(system, rng)
    assert compiled.order == ("plant", "gain")


def test_a_wrong_declaration_is_caught_and_the_block_treated_as_feed_through(rng):
    plant = declare_block(ct.nlsys(lambda t, x, u, params: -x, lambda t, x, u, params: x + u,
                                   states=1, inputs="u", outputs="y", name="plant"),
                          feedthrough=False)
    source = ct.nlsys(None, lambda t, x, u, params: [np.sin(t)], inputs=0, outputs="u",
                      name="source")
    system = ct.interconnect([plant, source], outlist=["y"], name="declared")
    with pytest.warns(EvaluationFallbackWarning, match="declared without direct feed-through"):
        compiled = compile_system(system)
    assert compiled.order == ("source", "plant")
    for t, x, u in random_points(system, rng):
        np.testing.assert_allclose(compiled.output(t, x), system.output(t, x, []), **TIGHT)


def test_only_interconnected_systems_are_compiled():
    with pytest.raises(TypeError, match="InterconnectedSystem"):
        compile_system(tc.arm_system())


# -- the benchmark's page -------------------------------------------------------------

def test_the_performance_page_shows_the_committed_benchmark():
    root = Path(__file__).resolve().parents[1]
    import sys
    sys.path.insert(0, str(root / "tests" / "benchmarks"))
    import performance_tables

    results = sorted((root / "tests" / "benchmarks" / "results").glob("*.json"))
    assert results, "no benchmark results committed"
    page = (root / "docs" / "performance.md").read_text()
    shown = re.search(r"<!-- tables -->\n(.*)<!-- /tables -->", page, re.S).group(1)
    assert shown == performance_tables.markdown(json.loads(results[-1].read_text()))
