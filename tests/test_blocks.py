"""Each block is a separate IO system with named signals; the diagram is wired by name."""

import control as ct
import numpy as np
import pytest

import twolink_ctl as tc
from conftest import LAW_NAMES


def test_arm_block_signals():
    arm = tc.arm_system()
    assert isinstance(arm, ct.NonlinearIOSystem)
    assert arm.name == "arm"
    assert arm.input_labels == ["tau[0]", "tau[1]"]
    assert arm.output_labels == ["q[0]", "q[1]", "dq[0]", "dq[1]"]
    assert arm.nstates == 4


def test_trajectory_block_matches_the_original_formulas():
    traj = tc.trajectory_system(tc.Sinusoid((0.2, 0.3), period=2.0))
    assert traj.name == "trajectory" and traj.ninputs == 0 and traj.nstates == 0
    t = 0.7
    w = np.pi / 2.0
    y = traj.output(t, [], [])
    expected = [0.2 * np.sin(w * t), 0.3 * np.cos(w * t),
                0.2 * w * np.cos(w * t), -0.3 * w * np.sin(w * t),
                -0.2 * w**2 * np.sin(w * t), -0.3 * w**2 * np.cos(w * t)]
    np.testing.assert_allclose(y, expected, rtol=1e-14)


def test_trajectory_derivatives_are_consistent():
    traj = tc.Sinusoid((0.1, -0.4), period=0.7)
    t, h = 1.234, 1e-6
    q0, dq0, ddq0 = traj.desired(t)
    qp, dqp, _ = traj.desired(t + h)
    qm, dqm, _ = traj.desired(t - h)
    np.testing.assert_allclose((qp - qm) / (2 * h), dq0, atol=1e-8)
    np.testing.assert_allclose((dqp - dqm) / (2 * h), ddq0, atol=1e-7)


@pytest.mark.parametrize("alias,name", [(1, "ct"), ("2", "ct-gravity"), (3, "pd-gravity"),
                                        ("4", "pid"), ("PID", "pid")])
def test_law_aliases(alias, name):
    assert tc.get_law(alias).name == name


def test_unknown_law_names_the_choices():
    with pytest.raises(tc.ParameterError, match=r"unknown control law 'pdi'.*did you mean .*'pid'"):
        tc.get_law("pdi")
    with pytest.raises(tc.ParameterError, match="allowed: ct"):
        tc.get_law(5)


def test_controller_blocks_read_only_what_their_law_uses():
    def labels(*names):
        return [f"{name}[{i}]" for name in names for i in (0, 1)]

    assert tc.controller_system("ct").input_labels == labels("q", "dq", "ddq_d", "e", "de")
    assert tc.controller_system("ct-gravity").input_labels == labels("q", "ddq_d", "e", "de")
    assert tc.controller_system("pd-gravity").input_labels == labels("q", "e", "de")
    assert tc.controller_system("pid").input_labels == labels("q", "e", "de", "eps")
    assert tc.controller_system("pd").input_labels == labels("q", "e", "de")
    for law in LAW_NAMES:
        c = tc.controller_system(law)
        assert c.name == "controller" and c.nstates == len(tc.get_law(law).state_labels)
        assert c.output_labels == ["tau[0]", "tau[1]"]
        assert c.input_labels == labels(*tc.get_law(law).reads)


def test_controller_torques_follow_the_five_formulas(rng):
    model = tc.ArmParams(m1=1.3, m2=0.8, a1=0.9, a2=1.1, g=9.7)
    gains = tc.Gains(kp=49.0, kv=14.0, ki=77.0)
    signals = dict(zip(("q", "dq", "e", "de", "ddq_d", "eps"), rng.normal(size=(6, 2))))
    q, dq, e, de, ddq_d, eps = signals.values()
    m = tc.mass_matrix(q, model)
    v, g = tc.coriolis_vector(q, dq, model), tc.gravity_torque(q, model)
    pd = 14.0 * de + 49.0 * e
    expected = {
        "ct": m @ (ddq_d + pd) + v + g,
        "ct-gravity": m @ (ddq_d + pd) + g,
        "pd-gravity": m @ pd + g,
        "pid": m @ (pd + 77.0 * eps) + g,
        "pd": pd + g,
    }
    for law, tau in expected.items():
        c = tc.controller_system(law, model, gains)
        u = np.concatenate([signals[name] for name in tc.get_law(law).reads])
        np.testing.assert_allclose(c.output(0.0, [], u), tau, rtol=1e-13)


def test_controller_reads_its_numbers_from_params(rng):
    """Gains and the believed arm come from python-control's params."""
    c = tc.controller_system("ct")
    u = rng.normal(size=c.ninputs)
    other = tc.controller_system("ct", tc.ArmParams(m2=1.7), tc.Gains(kp=64.0, kv=16.0))
    np.testing.assert_allclose(
        c.output(0.0, [], u, params={"kp": 64.0, "kv": 16.0, "m2": 1.7}),
        other.output(0.0, [], u), rtol=1e-14)
    # A controller given its own model reads model_m2 and ignores the plant's m2.
    np.testing.assert_allclose(other.output(0.0, [], u, params={"m2": 5.0}),
                               other.output(0.0, [], u), rtol=1e-14)


def test_integrator_block_integrates():
    integ = tc.integrator_system()
    assert integ.name == "integrator"
    assert integ.input_labels == ["e[0]", "e[1]"] and integ.output_labels == ["eps[0]", "eps[1]"]
    t = np.linspace(0, 2, 201)
    resp = ct.input_output_response(integ, t, np.vstack([np.ones_like(t), t]))
    np.testing.assert_allclose(resp.outputs[0], t, atol=1e-12)
    np.testing.assert_allclose(resp.outputs[1], t**2 / 2, atol=1e-9)


@pytest.mark.parametrize("law", LAW_NAMES)
def test_closed_loop_is_an_interconnection_of_separate_blocks(law):
    sys = tc.closed_loop(law)
    assert isinstance(sys, ct.InterconnectedSystem)
    names = [s.name for s in sys.syslist]
    assert len(names) == len(set(names))
    assert {"arm", "trajectory", "controller"} <= set(names)
    integral = tc.get_law(law).integral_action
    assert ("integrator" in names) == integral
    assert sys.nstates == 4 + 2 * integral + len(tc.get_law(law).state_labels)
    assert sys.ninputs == 0
    assert {"q[0]", "e[1]", "tau[1]", "q_d[0]"} <= set(sys.output_labels)
    assert ("eps[0]" in sys.output_labels) == integral


def test_other_laws_have_no_integrator_poles_at_the_origin():
    for law in (name for name in LAW_NAMES if not tc.get_law(name).integral_action):
        lin = tc.closed_loop(law, reference="input").linearize(
            [0, 0, 0, 0], np.zeros(tc.closed_loop(law, reference="input").ninputs))
        assert np.min(np.abs(lin.poles())) > 1.0


def test_reference_as_input_form():
    sys = tc.closed_loop("pd-gravity", reference="input")
    assert "trajectory" not in [s.name for s in sys.syslist]
    assert sys.input_labels == ["q_d[0]", "q_d[1]", "dq_d[0]", "dq_d[1]"]
    assert tc.closed_loop("ct", reference="input").ninputs == 6


def test_closed_loop_right_hand_side_is_the_flat_models(rng):
    """One evaluation of the wired diagram equals the hand-written loop."""
    from reference import flat_rhs

    from reference import LAW_NUMBER

    for law, number in LAW_NUMBER.items():
        sys = tc.closed_loop(law)
        rhs, _ = flat_rhs(number)
        for _ in range(5):
            t = rng.uniform(0, 5)
            x = rng.normal(size=8)
            labels = sys.state_labels
            order = ["arm_q[0]", "arm_q[1]", "arm_dq[0]", "arm_dq[1]",
                     "integrator_eps[0]", "integrator_eps[1]",
                     "controller_theta_hat[0]", "controller_theta_hat[1]"]
            xs = np.array([x[order.index(name)] for name in labels])
            got = sys.dynamics(t, xs, np.zeros(0))
            want = np.array(rhs(t, x))
            np.testing.assert_allclose(got, [want[order.index(name)] for name in labels],
                                       rtol=1e-12, atol=1e-12)
